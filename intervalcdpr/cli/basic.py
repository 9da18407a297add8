"""The small subcommands: ``robots``, ``show``, ``demo`` and ``verify``."""
from __future__ import annotations

from .options import check_outputs, write_json
from .progress import ProgressBar


def add_parsers(sub) -> None:
    s = sub.add_parser("demo", help="a small certified solve on a built-in robot (point mass on 3 cables)",
                       epilog="Example: intervalcdpr demo --json demo.json")
    s.add_argument("--json", metavar="OUT.json")
    s.add_argument("--certificate", metavar="CERT.json", help="write a certificate that `intervalcdpr verify` re-checks")
    s.add_argument("--quiet", action="store_true")
    s.set_defaults(func=cmd_demo)

    s = sub.add_parser("verify", help="re-check a certificate in arb only (exit 0 if every claim holds, 1 if not)",
                       description="Re-prove every claim of a certificate written by dgp, demo, wfw or sensitivity "
                                   "--certificate, with arb ball arithmetic only (no solver, no float tier). "
                                   "Exit status: 0 every claim holds, 1 a claim fails, 2 the file is malformed.",
                       epilog="Example: intervalcdpr verify cert.json")
    s.add_argument("file", help="the certificate (JSON)")
    s.set_defaults(func=cmd_verify)

    s = sub.add_parser("robots", help="list the built-in robots", epilog="Example: intervalcdpr robots")
    s.set_defaults(func=cmd_robots)

    s = sub.add_parser("show", help="describe (and draw) a robot", epilog="Example: intervalcdpr show ipanema1 --plot ipanema1.png")
    s.add_argument("robot", help="built-in name or robot file (.toml/.json)")
    s.add_argument("--plot", metavar="OUT.png")
    s.set_defaults(func=cmd_show)


def cmd_robots(args) -> int:
    from ..robot import builtin_names, load_robot

    for name in builtin_names():
        r = load_robot(name)
        print(f"{name:24s} {r.m} cables, dof {r.dof}  {r.title}")
    return 0


def cmd_show(args) -> int:
    from ..robot import load_robot

    check_outputs(args, pictures=("plot",))
    robot = load_robot(args.robot)
    print(robot.describe())
    if args.plot:
        from ..plotting import plot_robot

        plot_robot(robot, args.plot)
        print(f"wrote {args.plot}")
    return 0


def cmd_demo(args) -> int:
    """A small certified solve on a built-in robot: a point mass hanging from its three cables."""
    import numpy as np
    import sympy

    from ..expr import System
    from ..robot import load_robot
    from ..solver import Solver

    check_outputs(args, files=("json", "certificate"))
    robot = load_robot("berti2012-ex1")
    x, y, z = sympy.symbols("x y z")
    taus = sympy.symbols("tau1:4")
    P = sympy.Matrix([x, y, z])
    eqs = [(P - sympy.Matrix(c.base)).dot(P - sympy.Matrix(c.base)) - c.length ** 2 for c in robot.cables]
    pull = sum(((t / c.length) * (sympy.Matrix(c.base) - P) for t, c in zip(taus, robot.cables)), sympy.zeros(3, 1))
    eqs += list(pull + sympy.Matrix(robot.force))
    system = System(eqs, [x, y, z, *taus])
    lo = np.array([-20.0, -20.0, -20.0, 0.0, 0.0, 0.0])
    hi = np.array([20.0, 20.0, 20.0, 2.0, 2.0, 2.0])
    print(f"Point mass (load {[float(v) for v in robot.force]}) hanging from the 3 cables of {robot.name},")
    print("lengths " + ", ".join(f"{float(c.length):g}" for c in robot.cables) + ", tensions in [0, 2]:")
    print(f"  {len(eqs)} equations {system.names} over the box x,y,z in [-20, 20], tau in [0, 2]")
    bar = ProgressBar("solve", args.quiet)
    res = Solver(system).solve(lo, hi, progress=bar)
    bar.done()
    for s in res.solutions:
        w = float(np.max(s.exist_hi - s.exist_lo))
        print(f"  equilibrium P = ({s.x[0]:.6f}, {s.x[1]:.6f}, {s.x[2]:.6f})  tensions "
              f"({s.x[3]:.6f}, {s.x[4]:.6f}, {s.x[5]:.6f})  certified (arb): {str(s.certified).lower()}  "
              f"existence box width {w:.1e}")
    print(f"complete: {str(res.complete).lower()}  solutions: {len(res.solutions)}  undecided boxes: "
          f"{len(res.undecided_lo)}  boxes: {res.stats.boxes}  time: {res.stats.time['total']:.2f} s")
    if args.json:
        write_json(args.json, res.to_dict())
    if args.certificate:
        from ..certificate import root_certificate, root_problem

        prob = root_problem(system.equations, system.symbols,
                            [(s.unique_lo, s.unique_hi) for s in res.solutions if s.certified],
                            {"label": "point mass on the 3 cables of berti2012-ex1",
                             "search_box": [lo.tolist(), hi.tolist()]},
                            exist=[(s.exist_lo, s.exist_hi) for s in res.solutions if s.certified])
        cert = root_certificate([prob], {"complete": res.complete})
        write_json(args.certificate, cert)
    return 0 if res.complete else 1


def cmd_verify(args) -> int:
    from certify.certificates import verify_file

    v = verify_file(args.file)
    for line in v.lines:
        print(line)
    return 0 if v.ok else 1
