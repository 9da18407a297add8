#!/usr/bin/env python
"""All the solutions of the 6-cable catenary inverse kinematics (solvers.ik), certified.

The robot of tests/test_ik_catenary.py (six 0.3 kg/m cables from the floor holding a buoyant
platform, tensions at most 50 N) at the pose (0.1, 0.05, 1) m, (0, 0, 5) degrees, for two
searched domains ``H_i >= h_min`` (0.5 N as in the test, and the default 1e-3 t_max = 0.05 N).
For each: wall time of ``inverse_kinematics`` (sympy set-up and the arb re-check included), the
search's own time, boxes, boxes per second of the search, solutions (certified), complete.

Run::

    python benchmarks/bench_ik.py                       # writes benchmarks/results/ik-catenary.json
    python benchmarks/bench_ik.py --label before --max-boxes 2000   # e.g. on an older checkout

``--label`` names the run; the results file keeps the runs of other labels (so a run of an older
checkout, ``PYTHONPATH=<checkout> python benchmarks/bench_ik.py --label before``, sits beside the
current one).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))

from _env import environment, speed_probe  # noqa: E402
from test_ik_catenary import POSE, below_robot  # noqa: E402

import solvers.ik  # noqa: E402
from solvers.ik import inverse_kinematics  # noqa: E402

OUT = os.path.join(os.path.dirname(__file__), "results", "ik-catenary.json")


def run_case(h_min: float, max_boxes: int | None, time_limit: float | None) -> dict:
    t = time.perf_counter()
    res = inverse_kinematics(below_robot(), POSE, "catenary", h_min=h_min, max_boxes=max_boxes,
                             time_limit=time_limit)
    wall = time.perf_counter() - t
    search = res.stats.get("search_time_s")
    boxes = res.stats["boxes"]
    return {"h_min": h_min, "wall_s": round(wall, 2), "search_s": None if search is None else round(search, 2),
            "boxes": boxes, "boxes_per_s": round(boxes / (search if search else wall), 1),
            "solutions": len(res.solutions), "certified": sum(bool(s.certified) for s in res.solutions),
            "complete": res.complete, "status": res.stats["status"],
            "horizontal_forces": [[round(c.horizontal_force, 6) for c in s.cables] for s in res.solutions]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--label", default="current")
    ap.add_argument("--max-boxes", type=int, default=None)
    ap.add_argument("--time-limit", type=float, default=600.0)
    ap.add_argument("--h-min", type=float, nargs="+", default=[0.5, 0.05])
    ap.add_argument("--out", default=OUT)
    args = ap.parse_args(argv)
    probe0 = speed_probe()
    env = environment(("sympy", "flint"))
    env["solvers_path"] = os.path.dirname(solvers.ik.__file__)
    cases = [run_case(h, args.max_boxes, args.time_limit) for h in args.h_min]
    run = {"environment": env, "speed_probe_ms": [round(probe0, 1), round(speed_probe(), 1)],
           "settings": {"pose": POSE, "max_boxes": args.max_boxes, "time_limit": args.time_limit},
           "cases": cases}
    data = {}
    if os.path.exists(args.out):
        with open(args.out) as f:
            data = json.load(f)
    data.setdefault("robot", "tests/test_ik_catenary.py below_robot()")
    data.setdefault("runs", {})[args.label] = run
    with open(args.out, "w") as f:
        json.dump(data, f, indent=1)
    print("| label | h_min | wall (s) | search (s) | boxes | boxes/s | certified | complete |")
    print("|---|---|---|---|---|---|---|---|")
    for c in cases:
        print(f"| {args.label} | {c['h_min']} | {c['wall_s']} | {c['search_s']} | {c['boxes']} | {c['boxes_per_s']} "
              f"| {c['certified']}/{c['solutions']} | {c['complete']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
