"""The ``intervalcdpr`` command: a thin layer over the engine, ``solvers`` and ``certify``.

Exit status: 0 success, 1 a check failed (e.g. a run that is not complete when
``--require-complete`` is given), 2 bad input (one line on stderr naming the
field). Outputs are written to a temporary file and renamed, never half-written.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time

from . import __version__


class UsageError(Exception):
    """Bad input from the user: reported in one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: one line, exit 2
        raise UsageError(f"{self.prog}: {message}")


class ProgressBar:
    """A one-line progress display on stderr, shown only for runs longer than ``delay`` seconds."""

    def __init__(self, label: str, quiet: bool = False, delay: float = 1.0):
        self.label, self.quiet, self.delay = label, quiet, delay
        self.t0 = time.perf_counter()
        self.shown = False
        self.last = 0.0

    def __call__(self, p) -> None:
        if self.quiet or not sys.stderr:
            return
        now = time.perf_counter()
        if now - self.t0 < self.delay or now - self.last < 0.2:
            return
        self.last = now
        frac = getattr(p, "volume_decided", 0.0)
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        msg = (f"\r{self.label} [{bar}] {100 * frac:5.1f}% decided  {p.boxes} boxes  "
               f"{p.rate:,.0f} boxes/s  {now - self.t0:6.1f} s")
        sys.stderr.write(msg)
        sys.stderr.flush()
        self.shown = True

    def done(self) -> None:
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _floats(text: str, what: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(f"{what}: expected comma-separated numbers, got {text!r}") from None
    for v in vals:
        if not math.isfinite(v):
            raise UsageError(f"{what}: {v} is not a finite number")
    return vals


def _write_json(path: str, data: dict) -> None:
    from .atomic import atomic_write_text
    from .paver import _json_default

    atomic_write_text(path, json.dumps(data, indent=2, default=_json_default))


# ----------------------------------------------------------------------------
def cmd_robots(args) -> int:
    from .robot import builtin_names, load_robot

    for name in builtin_names():
        r = load_robot(name)
        print(f"{name:24s} {r.m} cables, dof {r.dof}  {r.title}")
    return 0


def cmd_show(args) -> int:
    from .robot import load_robot

    robot = load_robot(args.robot)
    print(robot.describe())
    if args.plot:
        from .plotting import plot_robot

        plot_robot(robot, args.plot)
        print(f"wrote {args.plot}")
    return 0


def cmd_dgp(args) -> int:
    from solvers.dgp import solve_dgp

    from .robot import load_robot

    robot = load_robot(args.robot)
    lengths = None
    if args.lengths is not None:
        lengths = [str(v) for v in _floats(args.lengths, "--lengths")]
        if len(lengths) != robot.m:
            raise UsageError(f"--lengths: {robot.name} has {robot.m} cables, got {len(lengths)} lengths")
        for i, v in enumerate(lengths, 1):
            if not float(v) > 0:
                raise UsageError(f"--lengths: length of cable {i} must be positive, got {v}")
    taut = "all"
    if args.taut != "all":
        sets = []
        for part in args.taut.split(";"):
            try:
                s = sorted({int(v) - 1 for v in part.split(",")})
            except ValueError:
                raise UsageError(f"--taut: expected 'all' or cable numbers like 1,3, got {args.taut!r}") from None
            if not s or s[0] < 0 or s[-1] >= robot.m:
                raise UsageError(f"--taut: cable numbers must be between 1 and {robot.m}")
            sets.append(tuple(s))
        taut = sets
    tension = None
    if args.tension_max is not None:
        if not (math.isfinite(args.tension_max) and args.tension_max > 0):
            raise UsageError(f"--tension-max: must be a positive number, got {args.tension_max}")
        tension = (0, repr(args.tension_max))
    if args.eps is not None and not (args.eps > 0):
        raise UsageError(f"--eps: must be positive, got {args.eps}")
    bar = ProgressBar("dgp", args.quiet)
    try:
        res = solve_dgp(robot, lengths, taut, tension, args.sign_free, eps=args.eps or 1e-8, backend=args.backend,
                        n_jobs=args.jobs, scheduler=args.scheduler, time_limit=args.time_limit, progress=bar,
                        checkpoint=args.checkpoint, formulation=args.formulation, max_boxes=args.max_boxes)
    except ValueError as exc:
        if str(exc).startswith("checkpoint "):
            raise UsageError(f"--checkpoint: {exc}") from None
        raise
    bar.done()
    out = res.to_dict()
    if not args.quiet:
        print(format_dgp_table(res))
    if args.json:
        _write_json(args.json, out)
    if args.certificate:
        from .certificate import root_certificate

        _write_json(args.certificate, root_certificate(res.certificate_problems,
                                                       {"robot": res.robot, "lengths": res.lengths,
                                                        "complete": res.complete}))
    if args.plot:
        from .plotting import plot_equilibria

        plot_equilibria(robot, res, args.plot)
    return 0 if res.complete or not args.require_complete else 1


def format_dgp_table(res) -> str:
    lines = [f"{'taut':10s} {'G (com)':>32s} {'tensions':>36s}  stable  certified"]
    for e in res.equilibria:
        taut = ",".join(str(i + 1) for i in e.taut) + (" (family)" if e.family else "")
        g = "(" + ", ".join(f"{v:8.4f}" for v in e.com) + ")"
        t = "(" + ", ".join(f"{v:.4f}" for v in e.tensions) + ")"
        st = {True: "yes", False: "no", None: "?"}[e.stable]
        lines.append(f"{taut:10s} {g:>32s} {t:>36s}  {st:6s}  {'yes' if e.certified else 'NO'}")
    und = len(res.undecided_boxes)
    lines.append(f"{len(res.equilibria)} equilibria ({sum(1 for e in res.equilibria if e.stable)} stable); "
                 f"complete: {str(res.complete).lower()}; undecided boxes: {und}; "
                 f"boxes: {res.stats['boxes']}; time: {res.stats['time_s']:.2f} s")
    return "\n".join(lines)


def cmd_demo(args) -> int:
    """A small certified solve on a built-in robot: a point mass hanging from its three cables."""
    import numpy as np
    import sympy

    from .expr import System
    from .robot import load_robot
    from .solver import Solver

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
        _write_json(args.json, res.to_dict())
    if args.certificate:
        from .certificate import root_certificate, root_problem

        prob = root_problem(system.equations, system.symbols,
                            [(s.unique_lo, s.unique_hi) for s in res.solutions if s.certified],
                            {"label": "point mass on the 3 cables of berti2012-ex1",
                             "search_box": [lo.tolist(), hi.tolist()]},
                            exist=[(s.exist_lo, s.exist_hi) for s in res.solutions if s.certified])
        cert = root_certificate([prob], {"complete": res.complete})
        _write_json(args.certificate, cert)
    return 0 if res.complete else 1


def cmd_verify(args) -> int:
    from .certificate import verify_file

    v = verify_file(args.file)
    for line in v.lines:
        print(line)
    return 0 if v.ok else 1


# ----------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="intervalcdpr", description="Certified analysis of cable-driven parallel robots by interval arithmetic.",
                epilog="Example: intervalcdpr dgp berti2012-ex1 --json out.json")
    p.add_argument("--version", action="version", version=f"intervalcdpr {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)

    s = sub.add_parser("demo", help="a small certified solve on a built-in robot (point mass on 3 cables)",
                       epilog="Example: intervalcdpr demo --json demo.json")
    s.add_argument("--json", metavar="OUT.json")
    s.add_argument("--certificate", metavar="CERT.json", help="write a certificate that `intervalcdpr verify` re-checks")
    s.add_argument("--quiet", action="store_true")
    s.set_defaults(func=cmd_demo)

    s = sub.add_parser("verify", help="re-check a certificate in arb only (exit 0 if every claim holds, 1 if not)",
                       epilog="Example: intervalcdpr verify cert.json")
    s.add_argument("file")
    s.set_defaults(func=cmd_verify)

    s = sub.add_parser("robots", help="list the built-in robots", epilog="Example: intervalcdpr robots")
    s.set_defaults(func=cmd_robots)

    s = sub.add_parser("show", help="describe (and draw) a robot", epilog="Example: intervalcdpr show ipanema1 --plot ipanema1.png")
    s.add_argument("robot", help="built-in name or robot file (.toml/.json)")
    s.add_argument("--plot", metavar="OUT.png")
    s.set_defaults(func=cmd_show)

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
    _common(s)
    s.add_argument("--json", metavar="OUT.json")
    s.add_argument("--plot", metavar="OUT.png")
    s.add_argument("--certificate", metavar="CERT.json", help="write the certificates (re-check: intervalcdpr verify)")
    s.add_argument("--checkpoint", metavar="DIR",
                   help="keep finished parts of the search in DIR; the same command run again resumes there")
    s.add_argument("--require-complete", action="store_true", help="exit 1 if the run is not complete")
    s.set_defaults(func=cmd_dgp)

    from certify.sensitivity import add_parser as add_sensitivity
    from certify.wfw import add_parser as add_wfw

    add_wfw(sub)
    add_sensitivity(sub)

    from .batch import add_parser as add_batch

    add_batch(sub)
    return p


def _common(s) -> None:
    s.add_argument("--jobs", type=int, default=2, metavar="N", help="worker processes (default 2)")
    s.add_argument("--backend", default="serial", choices=["serial", "loky", "dask"],
                   help="serial (default), loky (joblib processes) or dask (with --scheduler)")
    s.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address, e.g. tcp://10.0.0.1:8786")
    s.add_argument("--time-limit", type=float, metavar="S", help="stop after S seconds (result: complete false)")
    s.add_argument("--max-boxes", type=int, metavar="N", help="stop after N boxes (result: complete false)")
    s.add_argument("--quiet", action="store_true", help="no table, no progress bar")


def main(argv=None) -> int:
    from .certificate import CertificateError
    from .robot import RobotFileError

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if not getattr(args, "command", None):
            parser.print_help()
            return 0
        if getattr(args, "backend", None) == "dask" and not args.scheduler:
            raise UsageError("--backend dask: give the cluster with --scheduler ADDR")
        if getattr(args, "jobs", 1) is not None and getattr(args, "jobs", 1) < 1:
            raise UsageError("--jobs: must be at least 1")
        if getattr(args, "time_limit", None) is not None and not (args.time_limit > 0):
            raise UsageError("--time-limit: must be positive")
        if getattr(args, "max_boxes", None) is not None and args.max_boxes < 1:
            raise UsageError("--max-boxes: must be at least 1")
        return args.func(args)
    except (UsageError, RobotFileError, CertificateError) as exc:
        print(f"intervalcdpr: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("intervalcdpr: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into head & co.
        sys.stderr.close()
        return 0


if __name__ == "__main__":  # pragma: no cover
    # run the imported module's main: the analysis modules raise intervalcdpr.cli.UsageError,
    # a different class from this __main__ copy's
    from intervalcdpr.cli import main as _main

    sys.exit(_main())
