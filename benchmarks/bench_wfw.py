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

* ipanema1-frame-light: the whole frame with the first case's wrench set (3 kg weight, fx, fy in
  +-2 N, mz in +-0.1 N m) and tensions [1, 3000] N (about three quarters of the frame is feasible).

``--test hyperplane|witness|margin`` chooses the classifier's test (default: hyperplane; the
witness test is certify.wfw's tension-witness test). CPU seconds (``time.process_time``) are
recorded beside the wall time, after a warm-up classification of 27 small boxes with the same settings
(``cpu_warmup_s``: imports and loading the witness test's compiled kernels from numba's cache, once
per process; ``ms_per_box_cpu`` excludes it, ``ms_per_box_cpu_with_warmup`` includes it).
``--eps E ...`` overrides the cases' eps; ``--lp-spacing H`` takes the LP reference grid at spacing
H for every eps of a case (computed once; its CPU at the paving's own spacing is then estimated from
the measured CPU per grid point, ``cpu_lp_same_spacing_s``).

The ceiling (``ceiling``): a box straddling the WFW's boundary can be proven neither inner nor
outer. From the LP grid, the boundary's projected areas ``A_i = int |n_i| dA`` are counted as the
grid faces across which feasibility changes (times the face area); a layer of boxes of widths
``w_i`` straddling a surface has about ``sum_i A_i w_i`` of volume, half of it on the feasible side.
So at most ``1 - sum_i A_i w_i / (2 V_LP)`` of the LP-feasible volume can be certified with leaves of
widths ``w_i`` (the paving's boundary boxes' median widths).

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

from certify.wfw import WFWClassifier, wfw_paving, wrench_box_vertices, wrench_matrix  # noqa: E402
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
    {"robot": "ipanema1", "name": "ipanema1-frame-light", "mass": 3.0, "fxy": 2.0, "mz": 0.1,
     "domain": ([-2.0, -1.5, 0.0], [2.0, 1.5, 2.0]), "eps": [0.1, 0.05]},
]
TENSION = (1.0, 3000.0)


def in_boxes(x, lo, hi, batch=2000):
    out = np.zeros(len(x), bool)
    for s in range(0, len(lo), batch):
        l, h = lo[s:s + batch], hi[s:s + batch]
        out |= np.any(np.all((x[:, None, :] >= l[None]) & (x[:, None, :] <= h[None]), axis=2), axis=1)
    return out


def wrench_set(case):
    g = -9.81 * case["mass"]
    fz, mxy = case.get("fz", 0.0), case.get("mxy", 0.0)
    return wrench_box_vertices([-case["fxy"], -case["fxy"], g - fz, -mxy, -mxy, -case["mz"]],
                               [case["fxy"], case["fxy"], g + fz, mxy, mxy, case["mz"]])


def lp_grid(case, spacing):
    """The margin LP at every cell centre of a grid of the given spacing over the case's domain:
    points, feasibility, cell volume, grid shape, CPU and wall seconds."""
    rb = load_robot(case["robot"])
    V, tension = wrench_set(case), case.get("tension", TENSION)
    lo, hi = (np.asarray(d, float) for d in case["domain"])
    k = np.maximum(1, np.round((hi - lo) / spacing).astype(int))
    axes = [lo[i] + (np.arange(k[i]) + 0.5) * (hi[i] - lo[i]) / k[i] for i in range(3)]
    X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    t, c = time.perf_counter(), time.process_time()
    s = lp_margin(wrench_matrix(rb, X), V, *tension)
    return {"X": X, "feasible": s >= 0, "cell": float(np.prod((hi - lo) / k)), "shape": k, "spacing": spacing,
            "h": (hi - lo) / k, "cpu": time.process_time() - c, "wall": time.perf_counter() - t}


def projected_areas(grid) -> np.ndarray:
    """``A_i = int |n_i| dA`` of the feasible set's boundary inside the domain, from the grid faces
    across which the LP's feasibility changes."""
    f = grid["feasible"].reshape(grid["shape"]).astype(np.int8)
    h = grid["h"]
    return np.array([np.count_nonzero(np.diff(f, axis=i)) * np.prod(np.delete(h, i)) for i in range(3)])


def run_case(case, eps, backend, jobs, time_limit=None, test="hyperplane", lp=None):
    rb = load_robot(case["robot"])
    V = wrench_set(case)
    tension = case.get("tension", TENSION)
    lo, hi = (np.asarray(d, float) for d in case["domain"])
    c = time.process_time()
    # 27 small boxes over the domain: feasible and infeasible centres, so that every kernel is loaded
    g = lo + (hi - lo) * np.stack(np.meshgrid(*[[0.2, 0.5, 0.8]] * len(lo), indexing="ij"), -1).reshape(-1, len(lo))
    WFWClassifier(rb, *tension, V, None, test=test).classify(g, g + 0.01 * (hi - lo))
    cpu_warmup = time.process_time() - c
    t = time.perf_counter()
    c = time.process_time()
    pav = wfw_paving(rb, *tension, V, None, domain=(lo, hi), eps=eps, backend=backend, n_jobs=jobs,
                     time_limit=time_limit, test=test)
    t_pave = time.perf_counter() - t
    cpu_pave = time.process_time() - c
    vols = pav.volumes()
    grid = lp if lp is not None else lp_grid(case, eps)
    X, feas = grid["X"], grid["feasible"]
    n_same = int(np.prod(np.maximum(1, np.round((hi - lo) / eps))))
    cpu_lp = grid["cpu"] * n_same / len(X)                 # measured if the grid has the paving's spacing
    lp_vol = float(feas.sum()) * grid["cell"]
    certified_pts = in_boxes(X[feas], pav.inner_lo, pav.inner_hi)
    A = projected_areas(grid)
    w = (np.median(pav.boundary_hi - pav.boundary_lo, axis=0) if len(pav.boundary_lo)
         else np.full(3, eps))
    layer = float(A @ w)
    return {"robot": case.get("name", case["robot"]), "test": test, "tension": list(tension), "eps": eps,
            "vertices": len(V), "time_pave_s": t_pave, "cpu_pave_s": cpu_pave,
            "ms_per_box_cpu": 1e3 * cpu_pave / max(1, pav.stats.boxes), "cpu_warmup_s": cpu_warmup,
            "ms_per_box_cpu_with_warmup": 1e3 * (cpu_pave + cpu_warmup) / max(1, pav.stats.boxes),
            "boxes": pav.stats.boxes, "inner": len(pav.inner_lo), "outer": len(pav.outer_lo),
            "boundary": len(pav.boundary_lo), "vol_inner": vols["inner"], "vol_boundary": vols["boundary"],
            "vol_outer": vols["outer"], "vol_domain": float(np.prod(hi - lo)), "complete": pav.complete,
            "lp_spacing": grid["spacing"], "grid_points": len(X), "time_lp_s": grid["wall"],
            "cpu_lp_s": grid["cpu"], "cpu_lp_same_spacing_s": cpu_lp,
            "cpu_lp_same_spacing_measured": grid["spacing"] == eps, "lp_feasible_vol": lp_vol,
            "ratio_lp_over_pave": grid["wall"] * n_same / len(X) / t_pave if t_pave else float("nan"),
            "ratio_lp_over_pave_cpu": cpu_lp / cpu_pave if cpu_pave else float("nan"),
            "certified_fraction_vol": vols["inner"] / lp_vol if lp_vol else float("nan"),
            "certified_fraction_pts": float(certified_pts.mean()) if feas.any() else float("nan"),
            "ceiling": {"projected_areas_m2": A.tolist(), "leaf_widths": w.tolist(), "layer_vol": layer,
                        "fraction": 1.0 - 0.5 * layer / lp_vol if lp_vol else float("nan")}}


def table(rows) -> str:
    head = (f"{'robot':13s} {'eps':>7s} {'boxes':>7s} {'t_pave':>7s} {'V_inner':>9s} {'V_bound':>9s} "
            f"{'V_outer':>8s} {'grid':>6s} {'t_LP':>7s} {'LP/pave':>7s} {'V_LPfeas':>9s} {'cert_vol':>8s} {'cert_pts':>8s} "
            f"{'ceiling':>7s}")
    lines = [head]
    for r in rows:
        lines.append(f"{r['robot']:13s} {r['eps']:7.4f} {r['boxes']:7d} {r['time_pave_s']:7.1f} {r['vol_inner']:9.5f} "
                     f"{r['vol_boundary']:9.5f} {r['vol_outer']:8.5f} {r['grid_points']:6d} {r['time_lp_s']:7.1f} "
                     f"{r['ratio_lp_over_pave']:7.2f} {r['lp_feasible_vol']:9.5f} {r['certified_fraction_vol']:8.3f} "
                     f"{r['certified_fraction_pts']:8.3f} {r['ceiling']['fraction']:7.3f}"
                     + ("" if r["complete"] else "  (time limit)"))
    return "\n".join(lines)


def _commit() -> str | None:
    import subprocess

    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=os.path.dirname(os.path.abspath(__file__)),
                              capture_output=True, text=True, timeout=10).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "wfw.json"))
    ap.add_argument("--quick", action="store_true", help="only the coarser eps of each robot")
    ap.add_argument("--backend", default="serial", choices=["serial", "loky"])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--time-limit", type=float, default=110.0, help="per paving, seconds")
    ap.add_argument("--cases", nargs="*", help="names of the cases to run (default all)")
    ap.add_argument("--test", default="hyperplane", choices=["hyperplane", "witness", "margin"])
    ap.add_argument("--eps", type=float, nargs="*", help="override the cases' eps")
    ap.add_argument("--lp-spacing", type=float, help="one LP reference grid of this spacing per case")
    args = ap.parse_args(argv)
    rows = []
    for case in CASES:
        if args.cases and case.get("name", case["robot"]) not in args.cases:
            continue
        lp = lp_grid(case, args.lp_spacing) if args.lp_spacing else None
        for eps in args.eps or (case["eps"][:1] if args.quick else case["eps"]):
            r = run_case(case, eps, args.backend, args.jobs, args.time_limit, args.test, lp)
            rows.append(r)
            print(table([r]).splitlines()[-1], flush=True)
            write(args, rows)            # after every row: a long run keeps what it measured
    print()
    print(table(rows))
    print(f"wrote {args.out}")


def write(args, rows) -> None:
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    meta = {"date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "python": platform.python_version(),
            "machine": platform.machine(), "cpus": os.cpu_count(), "backend": args.backend, "tension": TENSION,
            "commit": _commit(), "load_average": list(os.getloadavg()), "argv": sys.argv[1:], "rows": rows}
    with open(args.out + ".tmp", "w") as fh:
        json.dump(meta, fh, indent=2)
    os.replace(args.out + ".tmp", args.out)


if __name__ == "__main__":
    main()
