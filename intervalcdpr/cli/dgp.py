"""``intervalcdpr dgp``: every equilibrium for given cable lengths, through :class:`solvers.job.DgpJob`."""
from __future__ import annotations

import functools

from .options import add_run_options, check_outputs, check_run_options, run_with_progress, floats, write_json


def add_parser(sub) -> None:
    s = sub.add_parser("dgp", help="all equilibria for given cable lengths (direct geometrico-static problem)",
                       epilog="Example: intervalcdpr dgp berti2012-ex1 --taut 1,2,3 --json berti.json")
    s.add_argument("robot", help="built-in name or robot file (.toml/.json)")
    s.add_argument("--lengths", metavar="L1,L2,...", help="cable lengths (default: the robot file's)")
    s.add_argument("--taut", default="all", metavar="all|1,3|1,2;2,3",
                   help="taut sets to solve: 'all' subsets (default) or cable numbers, sets separated by ';'")
    s.add_argument("--tension-max", type=float, metavar="T", help="tensions in [0, T] (default: the file's range, else unbounded)")
    s.add_argument("--sign-free", action="store_true", help="allow negative tensions (lists every real solution)")
    s.add_argument("--eps", type=float, help="width below which undecided boxes are not split (default 1e-8)")
    s.add_argument("--formulation", choices=("r1", "r3"), default="r1",
                   help="r1: points and tensions (default); r3: for 3 taut cables, points only with rank M <= 3 "
                        "(Berti et al.), tensions recovered and proven afterwards")
    add_run_options(s)
    s.add_argument("--json", metavar="OUT.json")
    s.add_argument("--plot", metavar="OUT.png")
    s.add_argument("--certificate", metavar="CERT.json", help="write the certificates (re-check: intervalcdpr verify)")
    s.add_argument("--checkpoint", metavar="DIR",
                   help="keep finished parts of the search in DIR; the same command run again resumes there")
    s.add_argument("--require-complete", action="store_true", help="exit 1 if the run is not complete")
    s.set_defaults(func=cmd_dgp)


def cmd_dgp(args) -> int:
    from solvers.job import DgpJob

    from ..robot import load_robot

    check_outputs(args, pictures=("plot",), files=("json", "certificate"), dirs=("checkpoint",))
    robot = load_robot(args.robot)
    lengths = None if args.lengths is None else [str(v) for v in floats(args.lengths, "--lengths")]
    job = DgpJob.from_options(robot, {"lengths": lengths, "taut": args.taut, "tension_max": args.tension_max,
                                      "sign_free": args.sign_free, "eps": args.eps, "formulation": args.formulation})
    check_run_options(args)
    run = functools.partial(job.run, record_tree=bool(args.certificate) and args.formulation == "r1")
    res = run_with_progress(run, args, "dgp")
    out = res.to_dict()
    if not args.quiet:
        print(format_dgp_table(res))
    if args.json:
        write_json(args.json, out)
    if args.certificate and res.certificate is not None:
        write_json(args.certificate, res.certificate)       # the whole answer (kind dgp)
    elif args.certificate:
        from ..certificate import root_certificate

        # R3: the roots kind (each listed box holds exactly one zero), not the whole answer
        write_json(args.certificate, root_certificate(res.certificate_problems,
                                                      {"robot": res.robot, "lengths": res.lengths,
                                                       "complete": res.complete}))
    if args.plot:
        from ..plotting import plot_equilibria

        plot_equilibria(job.robot, res, args.plot)
    return 0 if res.complete or not args.require_complete else 1


def format_dgp_table(res) -> str:
    """The equilibria of a :class:`~solvers.dgp.DGPResult` as a text table with a summary line."""
    lines = [f"{'taut':10s} {'G (com)':>32s} {'tensions':>36s}  stable  certified"]
    for e in res.equilibria:
        taut = ",".join(str(i + 1) for i in e.taut) + (" (family)" if e.family else "")
        g = "(" + ", ".join(f"{v:8.4f}" for v in e.com) + ")"
        t = "(" + ", ".join(f"{v:.4f}" for v in e.tensions) + ")"
        st = {True: "yes", False: "no", None: "?", "neutral": "neutral"}.get(e.stable, "?")
        lines.append(f"{taut:10s} {g:>32s} {t:>36s}  {st:6s}  {'yes' if e.certified else 'NO'}")
        if e.family:
            lines.append("    " + _family_line(e.family))
    for r in res.subsets:
        if r.slack_boundaries:
            lines.append(f"taut {','.join(str(i + 1) for i in r.taut)}: {_boundaries_text(r.slack_boundaries)}")
    und = len(res.undecided_boxes)
    neutral = sum(1 for e in res.equilibria if e.stable == "neutral")
    lines.append(f"{len(res.equilibria)} equilibria ({sum(1 for e in res.equilibria if e.stable is True)} stable"
                 f"{f', {neutral} neutral famil' + ('y' if neutral == 1 else 'ies') if neutral else ''}); "
                 f"complete: {str(res.complete).lower()}; undecided boxes: {und}; "
                 f"boxes: {res.stats['boxes']}; time: {res.stats['time_s']:.2f} s")
    return "\n".join(lines)


def _family_line(fam: dict) -> str:
    """One line describing a family: its dimension, what its parameter turns, its arcs or paving."""
    if fam.get("dim") == 3:
        c = fam["paving"]["counts"]
        return f"3-parameter family (every rotation about G): paving {c['inner']} inner, {c['boundary']} boundary boxes"
    axis = ", ".join(f"{v:.4f}" for v in fam["parameter"]["axis"])
    arcs = ", ".join(_arc_text(a) for a in fam["arcs"])
    return f"1-parameter family ({fam['branch']}), theta about ({axis}): {arcs}"


def _arc_text(arc: dict) -> str:
    a, b = arc["start"], arc["end"]
    if a["cable"] is None:
        return "the whole circle"
    return f"({a['theta'][0]:.6f}, {b['theta'][1]:.6f}) rad, ends: cable {a['cable']}, cable {b['cable']} at length"


def _boundaries_text(ends: list) -> str:
    """A set's slack boundaries (its solutions with one tension exactly 0), grouped by family."""
    groups: dict = {}
    for b in ends:
        key = (b["zero_tension_cable"], ",".join(str(c) for c in b.get("family_taut", [b["family_cable"]])))
        groups.setdefault(key, []).append(f"{b['theta'][0]:.6f}" if b.get("theta") else None)
    parts = []
    for (k, fam), thetas in groups.items():
        at = "a 2-D piece of its boundary" if None in thetas else "theta = " + ", ".join(thetas)
        parts.append(f"tension {k} = 0 at the ends of the families of {fam} ({at})")
    return f"{len(ends)} slack boundar{'y' if len(ends) == 1 else 'ies'}: " + "; ".join(parts)
