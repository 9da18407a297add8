"""``intervalcdpr servo``: Dallej et al.'s 3D pose visual servoing with sagging cables, simulated
(:mod:`control.servo`, docs/control.md)."""
from __future__ import annotations

import math

from ..errors import InputError
from .options import check_outputs, floats, write_json


def add_parser(sub) -> None:
    """Register ``intervalcdpr servo`` on an argparse ``subparsers`` object."""
    s = sub.add_parser("servo", help="simulate the vision-based control of a robot with sagging cables",
                       description="Dallej et al.'s 3D pose visual servoing (parabolic D_a, eqs 8-37) against a "
                                   "plant with elastic catenary cables, with noisy measurements; prints the "
                                   "final errors (Table III) beside the paper's.",
                       epilog="Example: intervalcdpr servo cogiro --runs 20 --seed 1 --json out.json")
    s.add_argument("robot", help="built-in name or robot file (.toml/.json), spatial, with mass_per_length")
    s.add_argument("--runs", type=int, default=10, metavar="N", help="noisy runs (default 10)")
    s.add_argument("--seed", type=int, default=1, help="seed of the noise generator (default 1)")
    s.add_argument("--start", default="0,0,2,0,0,0", metavar="x,y,z,rx,ry,rz",
                   help="initial pose, m and degrees (default: the paper's, CoGiRo's home pose)")
    s.add_argument("--goal", default="2,1,3,0,10,20", metavar="x,y,z,rx,ry,rz",
                   help="desired pose (default: the paper's (2, 1, 1) m, (0, 10, 20) deg from home)")
    s.add_argument("--gain", type=float, default=0.6, metavar="1/s", help="lambda (default 0.6)")
    s.add_argument("--period", type=float, default=0.1, metavar="S", help="sampling period (default 0.1)")
    s.add_argument("--duration", type=float, default=15.0, metavar="S", help="length of a run (default 15)")
    s.add_argument("--controller", default="parabolic", metavar="parabolic|straight",
                   help="the controller's cable model (default parabolic: the paper's D_a)")
    s.add_argument("--translation", default="current", metavar="current|fixed",
                   help="pose error's translation: the paper's ^m t_m* (current) or t - t* (fixed frame)")
    s.add_argument("--load", default="paper", metavar="paper|exact",
                   help="statics of D_a: constant load wrench (paper, eq 21) or its moment turning (exact)")
    s.add_argument("--stiffness", type=float, default=1.0e6, metavar="N",
                   help="axial stiffness EA of the plant's cables (default 1e6 N)")
    s.add_argument("--noise", default="0.05,2,0.2", metavar="m,deg,deg",
                   help="largest position error per coordinate, angle error per angle, tangent turn "
                        "(default the paper's 0.05,2,0.2)")
    s.add_argument("--feasibility", action="store_true",
                   help="also certify the tension feasibility (parabolic WFW) of boxes covering the noiseless run")
    s.add_argument("--json", metavar="OUT.json", help="write the results as JSON")
    s.add_argument("--quiet", action="store_true", help="no table")
    s.set_defaults(func=cmd_servo)


def _pose(text: str, what: str) -> tuple:
    v = floats(text, what)
    if len(v) != 6 or not all(math.isfinite(x) for x in v):
        raise InputError(f"{what}: expected 6 finite numbers x,y,z,rx,ry,rz (m, degrees)")
    return (tuple(v[:3]), tuple(v[3:]))


def cmd_servo(args) -> int:
    import numpy as np

    from control.experiments import convergence_rates, line_deviation, noisy_runs
    from control.kinematics import CableRobotData
    from control.plant import CatenaryPlant
    from control.servo import NO_NOISE, PAPER_TABLE_III, Noise, ServoSettings, simulate_servo, trajectory_feasibility

    from ..robot import load_robot

    check_outputs(args, files=("json",))
    if args.runs < 0:
        raise InputError(f"--runs: must be >= 0, got {args.runs}")
    if not (math.isfinite(args.stiffness) and args.stiffness > 0):
        raise InputError(f"--stiffness: must be a positive number of N, got {args.stiffness}")
    start, goal = _pose(args.start, "--start"), _pose(args.goal, "--goal")
    nz = floats(args.noise, "--noise")
    if len(nz) != 3:
        raise InputError("--noise: expected 3 numbers m,deg,deg")
    noise = Noise(*nz)
    settings = ServoSettings(gain=args.gain, period=args.period, duration=args.duration, controller=args.controller,
                             translation=args.translation, load=args.load)
    robot = load_robot(args.robot)
    data = CableRobotData.from_robot(robot)
    if data.m < 6:
        raise InputError(f"{robot.name}: the servo needs at least 6 cables, it has {data.m}")
    if np.any(data.weight <= 0):
        raise InputError(f"{robot.name}: mass_per_length: every cable needs a positive linear density")
    plant = CatenaryPlant(data, args.stiffness)
    try:
        clean = simulate_servo(plant, start, goal, settings, NO_NOISE, np.random.default_rng(0))
    except (RuntimeError, ValueError) as exc:       # the start pose: no taut equilibrium, no distribution
        raise InputError(f"--start: {exc}") from None
    out = {"robot": robot.name, "start": start, "goal": goal, "settings": clean.settings,
           "noise": {"translation": noise.translation, "rotation": noise.rotation, "tangent": noise.tangent},
           "plant": {"model": "elastic catenary", "stiffness_N": args.stiffness}, "seed": args.seed}
    rates = convergence_rates(clean) if clean.completed else (None, None)
    out["noiseless"] = {"completed": clean.completed, "failure": clean.failure,
                        "final_translation_mm": 1000 * clean.final_translation,
                        "final_rotation_deg": clean.final_rotation, "rate_translation": rates[0],
                        "rate_rotation": rates[1], "line_deviation_m": line_deviation(clean, goal[0])}
    table, runs = noisy_runs(plant, start, goal, settings, noise, args.runs, args.seed)
    out["table_iii"] = table
    out["paper_table_iii"] = PAPER_TABLE_III
    out["runs_final"] = [{"translation_mm": 1000 * r.final_translation, "rotation_deg": r.final_rotation,
                          "completed": r.completed, "failure": r.failure} for r in runs]
    if args.feasibility:
        boxes = trajectory_feasibility(robot, clean)
        out["feasibility"] = [{"samples": [b.first, b.last], "lo": b.lo.tolist(), "hi": b.hi.tolist(),
                               "angles_lo": b.angles_lo.tolist(), "angles_hi": b.angles_hi.tolist(),
                               "verdict": b.verdict} for b in boxes]
    if not args.quiet:
        print(format_servo(out))
    if args.json:
        write_json(args.json, out)
    return 0


def _table_row(label: str, r: dict) -> str:
    """A row of Table III: mean +- standard deviation of the final translation and orientation errors."""
    return (f"{label:26s} {r['translation_mm'][0]:>8.1f} +- {r['translation_mm'][1]:<6.1f} "
            f"{r['orientation_deg'][0]:>8.3f} +- {r['orientation_deg'][1]:<6.3f}")


def format_servo(out: dict) -> str:
    """The results of ``cmd_servo`` as text."""
    s = out["settings"]
    n = out["noiseless"]
    lines = [f"servo {out['robot']}: gain {s['gain']} 1/s, period {s['period']} s, {s['duration']} s, "
             f"{s['controller']} controller, translation error {s['translation']}, load {s['load']}; "
             f"plant: elastic catenary, EA {out['plant']['stiffness_N']:g} N"]
    if n["completed"]:
        lines.append(f"noiseless: final errors {n['final_translation_mm']:.3f} mm, {n['final_rotation_deg']:.4f} deg; "
                     f"rates {n['rate_translation']:.4f} / {n['rate_rotation']:.4f} 1/s; "
                     f"{n['line_deviation_m']:.3f} m from the straight line")
    else:
        lines.append(f"noiseless: stopped ({n['failure']})")
    t = out["table_iii"]
    p = out["paper_table_iii"]
    lines.append(f"{'final errors':26s} {'translation (mm)':>18s} {'orientation (deg)':>18s}")
    lines.append(_table_row("Dallej et al. Table III", p))
    if t["completed"]:
        lines.append(_table_row(f"this, {t['completed']} of {t['runs']} runs", t))
    else:
        lines.append(f"this: no completed run of {t['runs']}")
    if "feasibility" in out:
        v = [b["verdict"] for b in out["feasibility"]]
        lines.append(f"tension feasibility (parabolic WFW): {len(v)} boxes over the noiseless run: "
                     + ", ".join(f"{v.count(k)} {k}" for k in ("feasible", "undecided", "infeasible")))
    return "\n".join(lines)
