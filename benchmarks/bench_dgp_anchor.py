"""The DGP with the load point at a platform anchor, over every taut set (issue 17).

Robots (built here, not in ../shared/cases): Berti's Example 1 geometry with G at B_1 and lengths
(7.5, 12.5, 30) and (7.5, 10.5, 14), and Carricato's 4-cable robot with G at B_1 (lengths 6, 7, 8,
9, tensions in [0, 2]; its 15 sets take minutes, so tests/test_dgp_families.py runs only the sets
that exercise the pair families). Prints one Markdown row per taut set (status, how it was decided,
equilibria or families, slack boundaries, undecided boxes, boxes, CPU s) and writes
benchmarks/results/dgp-anchor.json.

    python benchmarks/bench_dgp_anchor.py                    # ~5-10 min on the shared machine
    python benchmarks/bench_dgp_anchor.py --only berti       # the two 3-cable robots, ~1 min
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pathlib
import sys
import time

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):   # one core is one core
    os.environ.setdefault(_var, "1")

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))          # this checkout's packages, not an installed copy
sys.path.insert(0, str(HERE))
from _env import ROOT, environment, speed_probe  # noqa: E402

from intervalcdpr.robot import load_robot  # noqa: E402
from solvers.dgp import solve_dgp  # noqa: E402


def _at_anchor(robot, k=0):
    return dataclasses.replace(robot, point=tuple(robot.cables[k].platform))


def _summary(e) -> dict:
    """An equilibrium's JSON without the bulky parts (boxes, a three-parameter family's paving)."""
    d = e.to_dict()
    d.pop("box", None)
    if d["family"] and "paving" in d["family"]:
        d["family"] = {**d["family"], "paving": {"counts": d["family"]["paving"]["counts"]}}
    return d


def cases(only: str | None):
    out = [("berti G=B1, 7.5,12.5,30", _at_anchor(load_robot("berti2012-ex1").with_lengths(["7.5", "12.5", "30"])),
            None),
           ("berti G=B1, 7.5,10.5,14", _at_anchor(load_robot("berti2012-ex1").with_lengths(["7.5", "10.5", "14"])),
            None),
           ("carricato G=B1, 6,7,8,9", _at_anchor(load_robot("carricato2012-4cable")), (0, 2))]
    return [c for c in out if only is None or c[0].startswith(only)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("berti", "carricato"))
    ap.add_argument("--time-limit", type=float, default=900.0, help="per taut set (s)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "dgp-anchor.json"))
    args = ap.parse_args()
    doc = {"environment": environment(["sympy", "flint"]), "speed_probe_ms": {"start": speed_probe()},
           "time_limit_s": args.time_limit, "runs": []}
    print("| robot | taut | status | decided by | equilibria (families) | slack boundaries | undecided | boxes | CPU s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, robot, tension in cases(args.only):
        t0 = time.process_time()
        res = solve_dgp(robot, taut="all", tension=tension, time_limit=args.time_limit)
        cpu = time.process_time() - t0
        rows = []
        for s in res.subsets:
            eq = [e for e in res.equilibria if e.taut == s.taut]
            fams = sum(1 for e in eq if e.family)
            taut = ",".join(str(i + 1) for i in s.taut)
            print(f"| {name} | {taut} | {s.status} | {s.mode} | {len(eq)} ({fams}) | {len(s.slack_boundaries)} | "
                  f"{s.undecided} | {s.boxes} | {s.time:.1f} |", flush=True)
            rows.append({"taut": [i + 1 for i in s.taut], "status": s.status, "mode": s.mode, "equilibria": len(eq),
                         "families": fams, "slack_boundaries": len(s.slack_boundaries), "undecided": s.undecided,
                         "boxes": s.boxes, "time_s": s.time})
        doc["runs"].append({"robot": name, "complete": res.complete, "cpu_s": cpu, "sets": rows,
                            "equilibria": [_summary(e) for e in res.equilibria]})
        print(f"| {name} | all | complete: {str(res.complete).lower()} | | {len(res.equilibria)} | | "
              f"{len(res.undecided_boxes)} | {res.stats['boxes']} | {cpu:.1f} (CPU) |", flush=True)
    doc["speed_probe_ms"]["end"] = speed_probe()
    pathlib.Path(args.out).write_text(json.dumps(doc, indent=1, default=float))


if __name__ == "__main__":
    main()
