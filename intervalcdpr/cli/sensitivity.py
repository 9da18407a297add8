"""``intervalcdpr sensitivity``: certified kinematic-sensitivity maps, through :class:`certify.jobs.SensitivityJob`."""
from __future__ import annotations

import time

import numpy as np

from .options import add_run_options, check_outputs, check_run_options, run_with_progress

def add_parser(subparsers):
    """Register ``intervalcdpr sensitivity`` on an argparse subparsers object; returns the subparser."""
    s = subparsers.add_parser(
        "sensitivity", help="certified kinematic-sensitivity map / FKS (c = inf), planar or spatial robot",
        description="Pave the positions (x, y) of a planar robot, or (x, y, z) of a spatial one, at fixed "
                    "orientation into boxes proven sigma <= sigma_d (inner), proven sigma > sigma_d (outer) and "
                    "boundary boxes. Jacobian rows use non-normalized leg vectors unless --unit-legs.",
        epilog="Examples: intervalcdpr sensitivity khalilpour2012-3rpr --index point --norm inf --sigma-d 0.35 "
               "--orientation 45 --domain x=[-1.25,1.25],y=[-1.25,1.25] --plot map.png;  "
               "intervalcdpr sensitivity ipanema1 --sigma-d 1.5 --orientation 0,0,0 "
               "--domain x=[-0.5,0.5],y=[-0.5,0.5],z=[0.5,1.5] --eps 0.1 --out map.npz "
               "(negative first angle: --orientation=-10,0,0)")
    s.add_argument("robot", help="built-in name or robot file (.toml/.json): planar with 3 or 4 legs, "
                                 "or spatial (6 DOF) with at least 6 cables")
    s.add_argument("--index", default="point", choices=["point", "rotation"], help="point displacement (default) or rotation")
    s.add_argument("--norm", default="inf", choices=["inf", "2"], help="objective norm f (default inf)")
    s.add_argument("--sigma-d", type=float, required=True, metavar="S", help="desired sensitivity bound")
    s.add_argument("--orientation", required=True, metavar="PHI|RX,RY,RZ",
                   help="platform orientation in degrees: phi (planar), or rx,ry,rz with R = Rz Ry Rx (spatial)")
    s.add_argument("--controllable", action="store_true",
                   help="FKS: also require wrench closure (planar robots with 4 cables only)")
    s.add_argument("--unit-legs", action="store_true", help="normalize the leg vectors (sigma_p >= 1 then)")
    s.add_argument("--domain", metavar="x=[a,b],y=[c,d][,z=[e,f]]",
                   help="positions to pave, z too for spatial robots (default: around the anchors)")
    s.add_argument("--eps", type=float, default=0.05, metavar="E", help="no bisection below this width (default 0.05)")
    s.add_argument("--design-index", action="store_true",
                   help="also enclose the smallest sigma_d that covers the whole domain (max of sigma over it; "
                        "relative tolerance 1e-4 planar, 1e-2 spatial)")
    s.add_argument("--out", metavar="MAP.npz", help="paving + per-box bounds (NPZ) and a JSON sidecar")
    s.add_argument("--checkpoint", metavar="DIR",
                   help="keep finished parts of the paving in DIR; the same command run again resumes there")
    s.add_argument("--certificate", metavar="CERT.json",
                   help="write a certificate of the inner and outer boxes (re-check: "
                        "intervalcdpr verify CERT.json)")
    s.add_argument("--plot", metavar="OUT.png")
    s.add_argument("--bound-plot", metavar="OUT.png",
                   help="colour map of the certified upper bound of sigma on a grid of boxes of side --eps")
    add_run_options(s)
    s.set_defaults(func=cmd_sensitivity)
    return s


def cmd_sensitivity(args) -> int:
    from certify.jobs import SensitivityJob
    from certify.plots import plot_bound_map, plot_map
    from certify.sensitivity import BOUND_GRID_MAX, default_domain, design_index

    from ..errors import InputError
    from ..robot import load_robot

    check_outputs(args, pictures=("plot", "bound_plot"), npz=("out",), files=("certificate",), dirs=("checkpoint",))
    robot = load_robot(args.robot)
    job = SensitivityJob.from_options(robot, {
        "sigma_d": args.sigma_d, "orientation": args.orientation, "index": args.index, "norm": args.norm,
        "domain": args.domain, "eps": args.eps, "unit_legs": args.unit_legs, "controllable": args.controllable})
    check_run_options(args)
    if args.bound_plot:
        blo, bhi = job.domain if job.domain is not None else default_domain(robot, job.phi)
        cells = np.prod(np.maximum(1, np.ceil((np.asarray(bhi) - np.asarray(blo))[:2] / job.eps)))
        if cells > BOUND_GRID_MAX:
            raise InputError(f"--bound-plot: {int(cells)} cells of side --eps {job.eps:g} is too fine "
                             f"(at most {BOUND_GRID_MAX}); use a larger --eps")
    res = run_with_progress(job.run, args, "sensitivity")
    pv = res.paving
    di = None
    if args.design_index:
        dlo, dhi = res.domain
        # spatial: coarser (the number of boxes grows as (1 / eps)^3 near the maximum)
        frac, rtol = (1e-3, 1e-4) if robot.dof == 3 else (1e-2, 1e-2)
        di = design_index(robot, job.phi, job.index, job.norm, (dlo, dhi), job.unit_legs,
                          eps=frac * float(np.max(dhi - dlo)), rtol=rtol)
        res.extra["design_index"] = {"lower": di.lower, "upper": di.upper, "complete": di.complete,
                                     "boxes": di.boxes, "argmax_lo": di.argmax_lo, "argmax_hi": di.argmax_hi,
                                     "meaning": "lower <= max of sigma over the domain <= upper (sensitivity only)"}
    if not args.quiet:
        c, v = pv.counts(), pv.volumes()
        l, u = res.index_enclosure()
        print(f"{robot.name}: {'FKS ' if job.controllable else ''}{job.index} sensitivity, c = inf, f = {job.norm}, "
              f"sigma_d = {job.sigma_d:g}, "
              f"{'phi' if robot.dof == 3 else 'rx, ry, rz'} = {args.orientation} deg, legs "
              f"{'unit' if job.unit_legs else 'non-normalized'}")
        area = "area" if robot.dof == 3 else "volume"
        print(f"  inner (criterion holds everywhere): {c['inner']} boxes, {area} {v['inner']:.4f}")
        print(f"  outer (criterion fails everywhere): {c['outer']} boxes, {area} {v['outer']:.4f}")
        print(f"  boundary (undecided at eps {job.eps:g}): {c['boundary']} boxes, {area} {v['boundary']:.4f}")
        if c["unexplored"]:
            print(f"  unexplored (budget): {c['unexplored']} boxes, {area} {v['unexplored']:.4f}")
        print(f"  max sigma over the domain in [{l:.6g}, {u:.6g}] (from this paving)")
        print(f"  complete: {str(pv.complete).lower()}; boxes: {pv.stats.boxes}; time: {res.elapsed:.2f} s")
        if di is not None:
            print(f"  design index (smallest sigma_d covering the domain) in [{di.lower:.6g}, {di.upper:.6g}]"
                  f"{'' if di.complete else ' (budget reached)'}")
    if args.out:
        res.save(args.out)
    if args.plot:
        plot_map(res, args.plot, robot)
    if args.bound_plot:
        try:
            plot_bound_map(res, args.bound_plot)
        except ValueError as exc:
            raise InputError(f"--bound-plot: {exc}") from None
    if args.certificate:
        from certify.sensitivity_certificate_writer import sensitivity_certificate

        from ..certificate import write_certificate, written_line

        t1 = time.perf_counter()
        cert, rep = sensitivity_certificate(robot, res, meta={"complete": pv.complete})
        write_certificate(args.certificate, cert)
        if not args.quiet:
            print(written_line(args.certificate, rep, time.perf_counter() - t1))
    return 0
