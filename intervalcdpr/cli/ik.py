"""``intervalcdpr ik``: cable lengths and tensions at a pose, through :class:`solvers.job.IkJob`."""
from __future__ import annotations

from .options import add_run_options, check_outputs, check_run_options, write_json


def add_parser(sub) -> None:
    """Register ``intervalcdpr ik`` on an argparse ``subparsers`` object."""
    s = sub.add_parser("ik", help="inverse kinematics: cable lengths, tensions and sag angles at a pose",
                       description="Unstrained cable lengths, tensions at both ends, tangents at the exit points "
                                   "and sag angles for a platform pose and the robot's load, with straight, "
                                   "parabolic (sagging) or catenary cables; certified in arb.",
                       epilog="Example: intervalcdpr ik cogiro --pose 2,1,3,0,10,20 --model parabolic")
    s.add_argument("robot", help="built-in name or robot file (.toml/.json)")
    s.add_argument("--pose", required=True, metavar="x,y,z,rx,ry,rz",
                   help="platform position (m) and angles (degrees), R = Rz(rz) Ry(ry) Rx(rx)")
    s.add_argument("--model", default="straight", metavar="straight|parabolic|catenary",
                   help="cable model (default straight; the sagging ones use mass_per_length, the catenary "
                        "also stiffness)")
    s.add_argument("--tension-distribution", default="mean", metavar="mean|min-norm",
                   help="more than 6 cables: chord tensions closest to the middle of their limits (mean, "
                        "default) or smallest (min-norm), limits enforced")
    s.add_argument("--h-min", type=float, metavar="N",
                   help="catenary with 6 cables: smallest horizontal cable force searched (default 1e-3 t_max)")
    s.add_argument("--json", metavar="OUT.json", help="write the result as JSON")
    add_run_options(s)
    s.set_defaults(func=cmd_ik)


def cmd_ik(args) -> int:
    from solvers.job import IkJob

    from ..robot import load_robot

    check_outputs(args, files=("json",))
    robot = load_robot(args.robot)
    job = IkJob.from_options(robot, {"pose": args.pose, "model": args.model,
                                     "tension_distribution": args.tension_distribution, "h_min": args.h_min})
    check_run_options(args)
    res = job.run(time_limit=args.time_limit, max_boxes=args.max_boxes)
    if not args.quiet:
        print(format_ik_table(res))
    if args.json:
        write_json(args.json, res.to_dict())
    return 0


def format_ik_table(res) -> str:
    """The solutions of an :class:`~solvers.ik.IkResult` as text tables."""
    pose = ", ".join(f"{v:g}" for v in res.pose)
    lines = [f"ik {res.robot} at ({pose}), {res.model} cables"
             + (f", tension distribution {res.distribution}" if res.distribution else "")]
    for k, s in enumerate(res.solutions, 1):
        lines.append(f"solution {k}: certified {'yes' if s.certified else 'NO'}")
        lines.append(f"  {'cable':>5s} {'length L0 (m)':>14s} {'chord (m)':>10s} {'T_A (N)':>10s} {'T_B (N)':>10s} "
                     f"{'dbeta (deg)':>11s}  tangent at A")
        for i, c in enumerate(s.cables, 1):
            t = "(" + ", ".join(f"{v:7.4f}" for v in c.tangent_a) + ")"
            flag = "" if c.within_limits else "  (tension limits not met)"
            lines.append(f"  {i:5d} {c.length:14.6f} {c.chord:10.6f} {c.tension_a:10.2f} {c.tension_b:10.2f} "
                         f"{c.sag_angle:11.4f}  {t}{flag}")
    lines.extend(f"note: {n}" for n in res.notes)
    lines.append(f"{len(res.solutions)} solution(s); complete: {str(res.complete).lower()}")
    return "\n".join(lines)
