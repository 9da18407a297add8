#!/usr/bin/env python
"""Certified WFW paving (certify.wfw) against an LP per grid point, IPAnema 1 and 2.

Setting (constant orientation R = I, tensions [1, 3000] N, external wrench box =
gravity plus a small box):

* IPAnema 1: 3 kg payload, fz = -29.43 N, fx, fy in [-2, 2] N, mz in [-0.1, 0.1] N m;
  domain x, y in [0, 0.4], z in [0.8, 1.2] m (a block off the vertical axis of symmetry,
  where near-degenerate column subsets keep boxes undecided);
* IPAnema 2: 30 kg, fz = -294.3 N, fx, fy in [-20, 20] N, mz in [-1, 1] N m; the same
  block scaled by 2.5 (x, y in [0, 1], z in [2, 3] m);
* ipanema1-edge: IPAnema 1 as above on x in [1.5, 1.9], y in [0, 0.4], z in [0.8, 1.2],
  a block crossing the WFW boundary (where a cable would need less than 1 N);
* ipanema1-frame: IPAnema 1's whole frame (the bounding box of the base anchors, 24 m^3), a 3 kg
  payload's weight plus fx, fy, fz in +-10 N and mx, my, mz in +-1 N m, tensions [1, 100] N
  (about a fifth of the frame is wrench-feasible).

``--test hyperplane|witness|margin`` chooses the classifier's test (default: hyperplane; the
witness test is certify.wfw's tension-witness test). CPU seconds (``time.process_time``) are
recorded beside the wall time.

Each paving stops after --time-limit seconds (default 110; "complete" false then).

For each of 2 values of eps: paving time, boxes, inner / boundary volume; an LP
(scipy HiGHS, margin LP of certify.wfw_reference.lp_margin) at every cell centre of a grid of
spacing eps over the domain: its time, the time ratio LP / paving, the LP-feasible
volume (cells x eps^3) and the fraction of it certified (inner volume / LP-feasible
volume, and fraction of LP-feasible grid points lying in an inner box).

Run::

    python benchmarks/bench_wfw.py                 # writes benchmarks/results/wfw.json
    python benchmarks/bench_wfw.py --quick         # coarse eps only
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from certify.wfw import wfw_paving, wrench_box_vertices, wrench_matrix  # noqa: E402
from certify.wfw_reference import lp_margin  # noqa: E402
from intervalcdpr.robot import load_robot  # noqa: E402

CASES = [
    {"robot": "ipanema1", "mass": 3.0, "fxy": 2.0, "mz": 0.1,
     "domain": ([0.0, 0.0, 0.8], [0.4, 0.4, 1.2]), "eps": [0.05, 0.025]},
    {"robot": "ipanema2", "mass": 30.0, "fxy": 20.0, "mz": 1.0,
     "domain": ([0.0, 0.0, 2.0], [1.0, 1.0, 3.0]), "eps": [0.125, 0.0625]},
    {"robot": "ipanema1", "name": "ipanema1-edge", "mass": 3.0, "fxy": 2.0, "mz": 0.1,
     "domain": ([1.5, 0.0, 0.8], [1.9, 0.4, 1.2]), "eps": [0.05, 0.025]},
    {"robot": "ipanema1", "name": "ipanema1-frame", "mass": 3.0, "fxy": 10.0, "fz": 10.0, "mxy": 1.0, "mz": 1.0,
     "tension": (1.0, 100.0), "domain": ([-2.0, -1.5, 0.0], [2.0, 1.5, 2.0]), "eps": [0.2, 0.1]},
]
TENSION = (1.0, 3000.0)


def in_boxes(x, lo, hi, batch=2000):
    out = np.zeros(len(x), bool)
    for s in range(0, len(lo), batch):
        l, h = lo[s:s + batch], hi[s:s + batch]
        out |= np.any(np.all((x[:, None, :] >= l[None]) & (x[:, None, :] <= h[None]), axis=2), axis=1)
    return out


def run_case(case, eps, backend, jobs, time_limit=None, test="hyperplane"):
    rb = load_robot(case["robot"])
    g = -9.81 * case["mass"]
    fz, mxy = case.get("fz", 0.0), case.get("mxy", 0.0)
    V = wrench_box_vertices([-case["fxy"], -case["fxy"], g - fz, -mxy, -mxy, -case["mz"]],
                            [case["fxy"], case["fxy"], g + fz, mxy, mxy, case["mz"]])
    tension = case.get("tension", TENSION)
    lo, hi = (np.asarray(d, float) for d in case["domain"])
    t = time.perf_counter()
    c = time.process_time()
    pav = wfw_paving(rb, *tension, V, None, domain=(lo, hi), eps=eps, backend=backend, n_jobs=jobs,
                     time_limit=time_limit, test=test)
    t_pave = time.perf_counter() - t
    cpu_pave = time.process_time() - c
    vols = pav.volumes()
    # grid of spacing eps (cell centres)
    k = np.maximum(1, np.round((hi - lo) / eps).astype(int))
    axes = [lo[i] + (np.arange(k[i]) + 0.5) * (hi[i] - lo[i]) / k[i] for i in range(3)]
    X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    cell = float(np.prod((hi - lo) / k))
    t = time.perf_counter()
    c = time.process_time()
    s = lp_margin(wrench_matrix(rb, X), V, *tension)
    t_lp = time.perf_counter() - t
    cpu_lp = time.process_time() - c
    feas = s >= 0
    lp_vol = float(feas.sum()) * cell
    certified_pts = in_boxes(X[feas], pav.inner_lo, pav.inner_hi)
    return {"robot": case.get("name", case["robot"]), "test": test, "tension": list(tension), "eps": eps,
            "vertices": len(V), "time_pave_s": t_pave, "cpu_pave_s": cpu_pave, "cpu_lp_s": cpu_lp,
            "ms_per_box_cpu": 1e3 * cpu_pave / max(1, pav.stats.boxes),
            "boxes": pav.stats.boxes, "inner": len(pav.inner_lo), "outer": len(pav.outer_lo),
            "boundary": len(pav.boundary_lo), "vol_inner": vols["inner"], "vol_boundary": vols["boundary"],
            "vol_outer": vols["outer"], "vol_domain": float(np.prod(hi - lo)), "complete": pav.complete,
            "grid_points": len(X), "time_lp_s": t_lp, "lp_feasible_vol": lp_vol,
            "ratio_lp_over_pave": t_lp / t_pave if t_pave else float("nan"),
            "ratio_lp_over_pave_cpu": cpu_lp / cpu_pave if cpu_pave else float("nan"),
            "certified_fraction_vol": vols["inner"] / lp_vol if lp_vol else float("nan"),
            "certified_fraction_pts": float(certified_pts.mean()) if feas.any() else float("nan")}


def table(rows) -> str:
    head = (f"{'robot':13s} {'eps':>7s} {'boxes':>7s} {'t_pave':>7s} {'V_inner':>9s} {'V_bound':>9s} "
            f"{'V_outer':>8s} {'grid':>6s} {'t_LP':>7s} {'LP/pave':>7s} {'V_LPfeas':>9s} {'cert_vol':>8s} {'cert_pts':>8s}")
    lines = [head]
    for r in rows:
        lines.append(f"{r['robot']:13s} {r['eps']:7.4f} {r['boxes']:7d} {r['time_pave_s']:7.1f} {r['vol_inner']:9.5f} "
                     f"{r['vol_boundary']:9.5f} {r['vol_outer']:8.5f} {r['grid_points']:6d} {r['time_lp_s']:7.1f} "
                     f"{r['ratio_lp_over_pave']:7.2f} {r['lp_feasible_vol']:9.5f} {r['certified_fraction_vol']:8.3f} "
                     f"{r['certified_fraction_pts']:8.3f}" + ("" if r["complete"] else "  (time limit)"))
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "wfw.json"))
    ap.add_argument("--quick", action="store_true", help="only the coarser eps of each robot")
    ap.add_argument("--backend", default="serial", choices=["serial", "loky"])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--time-limit", type=float, default=110.0, help="per paving, seconds")
    ap.add_argument("--cases", nargs="*", help="names of the cases to run (default all)")
    ap.add_argument("--test", default="hyperplane", choices=["hyperplane", "witness", "margin"])
    args = ap.parse_args(argv)
    rows = []
    for case in CASES:
        if args.cases and case.get("name", case["robot"]) not in args.cases:
            continue
        for eps in case["eps"][:1] if args.quick else case["eps"]:
            r = run_case(case, eps, args.backend, args.jobs, args.time_limit, args.test)
            rows.append(r)
            print(table([r]).splitlines()[-1], flush=True)
    print()
    print(table(rows))
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    meta = {"date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "python": platform.python_version(),
            "machine": platform.machine(), "cpus": os.cpu_count(), "backend": args.backend, "tension": TENSION,
            "rows": rows}
    with open(args.out + ".tmp", "w") as fh:
        json.dump(meta, fh, indent=2)
    os.replace(args.out + ".tmp", args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
