"""``intervalcdpr wfw``: the certified wrench-feasible workspace, through :class:`certify.jobs.WfwJob`."""
from __future__ import annotations

import time

import numpy as np

from .options import add_run_options, check_outputs, check_run_options, run_with_progress


def add_parser(subparsers):
    """Register ``intervalcdpr wfw`` on an argparse ``subparsers`` object; returns the parser."""
    s = subparsers.add_parser(
        "wfw", help="certified wrench-feasible workspace (constant orientation or an orientation box)",
        description="Pave the positions where the cables balance every external wrench of the required set "
                    "(W tau + w_ext = 0) with tensions in [tmin, tmax]. Inner boxes are certified.",
        epilog='Example: intervalcdpr wfw planar4-crossed --wrench "box: fx=[-5,5], fy=[-5,5], mz=[-1,1]" '
               "--tension 1,20 --eps 0.05 --plot wfw.png")
    s.add_argument("robot", help="built-in name or robot file (.toml/.json)")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--wrench", metavar='"box: fx=[a,b], ..."',
                   help="required external wrench box (planar fx, fy, mz; spatial fx, fy, fz, mx, my, mz; "
                        "missing components are 0; name=value for a fixed component)")
    g.add_argument("--wrench-vertices", metavar="FILE", help="vertices of the required wrench set, one per line")
    s.add_argument("--tension", required=True, metavar="TMIN,TMAX", help="tension bounds in N (0 <= tmin <= tmax)")
    s.add_argument("--orientation", metavar="fixed:rx,ry,rz|box:phi=[a,b]",
                   help="constant orientation in degrees: planar fixed:phi, spatial fixed:rx,ry,rz with "
                        "R = Rz Ry Rx (default 0); or an orientation box, planar box:phi=[a,b], spatial "
                        "box:rx=[a,b],ry=[c,d],rz=[e,f] (see --orientation-mode)")
    s.add_argument("--orientation-mode", metavar="total|maximal",
                   help="with an orientation box: total (feasible for every orientation, default) or "
                        "maximal (feasible for some orientation)")
    s.add_argument("--orientation-pieces", type=int, metavar="N",
                   help="with an orientation box: smallest orientation piece = range / N (default 64)")
    s.add_argument("--test", metavar="hyperplane|margin|witness",
                   help="certification test: hyperplane (default, mean-value refined), margin (interval "
                        "capacity margin) or witness (tension witnesses; strongest on spatial robots)")
    s.add_argument("--cable-model", metavar="straight|parabolic|catenary",
                   help="straight (default), parabolic or catenary (inextensible): sagging cables with the "
                        "robot's mass_per_length; tension limits at the winch end, cable weight included "
                        "(spatial robots)")
    s.add_argument("--domain", metavar="x=[a,b],y=[c,d](,z=[e,f])",
                   help="position box (default: bounding box of the base anchors)")
    s.add_argument("--eps", type=float, metavar="E", help="smallest box width (default: domain width / 64)")
    s.add_argument("--out", metavar="PAVING.npz", help="write the paving (NPZ + JSON sidecar)")
    s.add_argument("--plot", metavar="OUT.png", help="draw the paving")
    s.add_argument("--slice-z", type=float, metavar="Z", help="spatial robots: plot the slice at height Z")
    s.add_argument("--checkpoint", metavar="DIR",
                   help="keep finished parts of the paving in DIR; the same command run again resumes there")
    s.add_argument("--certificate", metavar="CERT.json",
                   help="write a certificate of the inner and outer boxes (constant orientation, or an "
                        "orientation box in total / maximal mode; sagging cables at a constant orientation; re-check: "
                        "intervalcdpr verify CERT.json)")
    add_run_options(s)
    s.set_defaults(func=cmd_wfw)
    return s


def cmd_wfw(args) -> int:
    """Pave, print a summary, optionally save, plot and certify."""
    from certify.jobs import WfwJob
    from certify.plots import plot_paving

    from ..errors import InputError
    from ..robot import load_robot

    check_outputs(args, pictures=("plot",), npz=("out",), files=("certificate",), dirs=("checkpoint",))
    robot = load_robot(args.robot)
    job = WfwJob.from_options(robot, {
        "wrench": args.wrench, "wrench_vertices": args.wrench_vertices, "tension": args.tension,
        "orientation": args.orientation, "orientation_mode": args.orientation_mode,
        "orientation_pieces": args.orientation_pieces, "test": args.test, "domain": args.domain, "eps": args.eps,
        "cable_model": args.cable_model})
    if args.certificate and job.cable_model != "straight" and job.mode is not None:
        raise InputError("--certificate: sagging-cable certificates are for a constant orientation")
    check_run_options(args)
    if args.slice_z is not None:
        if robot.dof != 6:
            raise InputError("--slice-z: only spatial robots have a z axis to slice")
        zlo, zhi = float(job.domain[0][2]), float(job.domain[1][2])
        if not zlo <= args.slice_z <= zhi:       # NaN fails too
            raise InputError(f"--slice-z: {args.slice_z} is outside the domain's z range [{zlo:g}, {zhi:g}]")
    clf = job.classifier()
    t0 = time.perf_counter()
    pav = run_with_progress(job.run, args, "wfw", clf)
    elapsed = time.perf_counter() - t0
    vols = pav.volumes()
    domain = job.domain
    if not args.quiet:
        total = float(np.prod(domain[1] - domain[0]))
        unit = "m^2" if robot.dof == 3 else "m^3"
        print(f"wfw {robot.name}: {len(job.vertices)} wrench vertices, tensions [{job.tmin:g}, {job.tmax:g}] N, "
              f"eps {job.eps:g}")
        if job.mode is not None:
            print(f"  {job.mode}-orientation workspace over "
                  + ", ".join(f"[{a:g}, {b:g}] deg" for a, b in np.asarray(job.rotation)))
        for k in ("inner", "boundary", "outer", "unexplored"):
            print(f"  {k:10s} {pav.counts()[k]:8d} boxes  {vols[k]:12.6g} {unit}  ({100 * vols[k] / total:5.1f}%)")
        print(f"complete: {str(pav.complete).lower()}; boxes: {pav.stats.boxes}; time: {elapsed:.2f} s")
    if args.out:
        pav.save(args.out, job.sidecar(pav, args.backend))
        if not args.quiet:
            print(f"wrote {args.out}")
    if args.plot:
        plot_paving(pav, job.robot, args.plot, slice_z=args.slice_z, caption=wfw_caption(job))
        if not args.quiet:
            print(f"wrote {args.plot}")
    if args.certificate:
        from certify.wfw_certificate_writer import wfw_certificate

        from ..certificate import write_certificate, written_line

        t1 = time.perf_counter()
        cert, rep = wfw_certificate(job.robot, clf, pav, {
            "domain": {"lo": domain[0].tolist(), "hi": domain[1].tolist()}, "eps": job.eps, "test": job.test,
            "complete": pav.complete, "orientation_mode": job.mode or "constant"}, domain=domain)
        write_certificate(args.certificate, cert)
        if not args.quiet:
            print(written_line(args.certificate, rep, time.perf_counter() - t1))
    return 0


def wfw_caption(job) -> str:
    """One line for a WFW picture: the tension range and the required wrench set."""
    from certify.options import WRENCH_NAMES

    names = WRENCH_NAMES[job.robot.dof]
    if "box_lo" in job.wrench:
        items = [f"{n}=[{a:g}, {b:g}]" if a != b else f"{n}={a:g}"
                 for n, a, b in zip(names, job.wrench["box_lo"], job.wrench["box_hi"]) if a != 0 or b != 0]
        wrench = "box " + (", ".join(items) if items else "0")
    else:
        wrench = f"{len(job.vertices)} vertices"
    return f"tensions in [{job.tmin:g}, {job.tmax:g}] N; required wrench set (N, N m): {wrench}"

