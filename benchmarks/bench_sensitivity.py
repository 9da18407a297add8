#!/usr/bin/env python
"""The seven runs of Table 5 of Khalilpour et al. (CableCon 2012): certified sensitivity / FKS maps.

Runs (constraint norm c = inf everywhere; the caption's "c = 2" is a typo, PROBLEMS.md §6.4):

==========  ======================  ===  =====  ==================  =========
robot       index                   f    eps    search area         published
==========  ======================  ===  =====  ==================  =========
3-RPR       point displacement      inf  0.05   2.5 x 2.5 = 6.25    764 s
3-RPR       rotational              inf  0.05   6.25                418 s
3-RPR       point displacement      2    0.05   6.25                1348 s
4-RPR       point displacement      inf  0.05   6.25                815 s
4-RPR       rotational              inf  0.05   6.25                513 s
4-RPR       point displacement      2    0.05   6.25                1128 s
CDRPM       FKS (point, f = inf)    inf  0.1    5 x 5 = 25.0        1783 s
==========  ======================  ===  =====  ==================  =========

Square search areas centred at the origin. 3-RPR: khalilpour2012-3rpr at phi = 45 deg, sigma_d = 0.35
(Figs 2-4). 4-RPR: khalilpour2012-4rpr at phi = 30 deg, sigma_d = 0.35 (Figs 6-7; the paper's Fig 8
uses 0.3 for f = 2, we keep 0.35 for all three so the runs are comparable). CDRPM: the chapter gives no
geometry, so planar4-crossed stands in, at phi = 30 deg with sigma_d = 0.45 (its sigma_p is 0.35-0.52
over its controllable workspace, so the paper's 0.3 would give an empty FKS). Non-normalized leg vectors
throughout (see certify/sensitivity.py).

Runs 8-9 (not in the paper): spatial maps of ipanema1 (8 cables, 6 DOF, redundant K) at the
orientation (rx, ry, rz) = (0, 0, 0) over the position box x in [-0.9, -0.3], y in [-0.6, 0],
z in [0.4, 1.0] (0.216 m^3), point displacement with f = inf and f = 2, sigma_d = 1.0.

The published times are MATLAB + INTLAB on a laptop Core i7 at 1.6 GHz; ours are wall-clock seconds of
``certify.sensitivity.sensitivity_map`` (serial backend unless ``--backend``), on whatever this machine is.
Different robots' geometry (assumed anchor placements) and a different paver make the box counts
incomparable; the table is a sanity check of scale, not a like-for-like race.

Run::

    python benchmarks/bench_sensitivity.py                      # writes benchmarks/results/sensitivity.{json,md}
    python benchmarks/bench_sensitivity.py --only 1 7 --out /tmp/s.json
    python benchmarks/bench_sensitivity.py --only 8 9 --out /tmp/spatial.json     # the spatial runs
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from certify.sensitivity import sensitivity_map  # noqa: E402
from intervalcdpr.robot import load_robot  # noqa: E402

RUNS = [
    # (label, robot, phi_deg, index, norm, sigma_d, eps, half side, controllable, published s)
    ("3-RPR point-displacement f=inf", "khalilpour2012-3rpr", 45, "point", "inf", 0.35, 0.05, 1.25, False, 764),
    ("3-RPR rotational f=inf", "khalilpour2012-3rpr", 45, "rotation", "inf", 0.35, 0.05, 1.25, False, 418),
    ("3-RPR point-displacement f=2", "khalilpour2012-3rpr", 45, "point", "2", 0.35, 0.05, 1.25, False, 1348),
    ("4-RPR point-displacement f=inf", "khalilpour2012-4rpr", 30, "point", "inf", 0.35, 0.05, 1.25, False, 815),
    ("4-RPR rotational f=inf", "khalilpour2012-4rpr", 30, "rotation", "inf", 0.35, 0.05, 1.25, False, 513),
    ("4-RPR point-displacement f=2", "khalilpour2012-4rpr", 30, "point", "2", 0.35, 0.05, 1.25, False, 1128),
    ("CDRPM FKS (planar4-crossed) f=inf", "planar4-crossed", 30, "point", "inf", 0.45, 0.1, 2.5, True, 1783),
    # spatial: orientation (rx, ry, rz) degrees, the domain as (lo, hi) instead of a half side
    ("IPAnema 1 spatial point-displacement f=inf", "ipanema1", (0.0, 0.0, 0.0), "point", "inf", 1.0, 0.05,
     ((-0.9, -0.6, 0.4), (-0.3, 0.0, 1.0)), False, None),
    ("IPAnema 1 spatial point-displacement f=2", "ipanema1", (0.0, 0.0, 0.0), "point", "2", 1.0, 0.05,
     ((-0.9, -0.6, 0.4), (-0.3, 0.0, 1.0)), False, None),
]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", type=int, nargs="*", help=f"run numbers 1..{len(RUNS)} (default all)")
    ap.add_argument("--backend", default="serial", choices=["serial", "loky"])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=str(HERE / "results" / "sensitivity.json"))
    ap.add_argument("--plots", metavar="DIR", help="also write one PNG per run into DIR")
    args = ap.parse_args(argv)
    rows = []
    for k, (label, name, phi, index, norm, sd, eps, half, ctrl, pub) in enumerate(RUNS, 1):
        if args.only and k not in args.only:
            continue
        robot = load_robot(name)
        spatial = isinstance(half, tuple)
        if spatial:
            dom = (np.array(half[0], dtype=float), np.array(half[1], dtype=float))
        else:
            dom = (np.array([-half, -half]), np.array([half, half]))
        t0 = time.perf_counter()
        c0 = time.process_time()
        res = sensitivity_map(robot, phi, index, norm, sd, dom, eps, controllable=ctrl,
                              backend=args.backend, n_jobs=args.jobs)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        pv = res.paving
        v, c = pv.volumes(), pv.counts()
        measure = float(np.prod(dom[1] - dom[0]))
        row = {"run": k, "label": label, "robot": name, "phi_deg" if not spatial else "orientation_deg": phi,
               "index": index, "norm": norm, "sigma_d": sd, "eps": eps,
               "volume_m3" if spatial else "area_m2": measure, "controllable": ctrl,
               "wall_s": wall, "cpu_s": cpu, "published_s": pub, "complete": pv.complete,
               "boxes_classified": pv.stats.boxes, "counts": c, "areas": v}
        rows.append(row)
        unit = "m^3" if spatial else "m^2"
        print(f"{k}. {label:36s} {wall:7.2f} s (published {pub if pub is not None else '-'} s)  inner {v['inner']:.3f}  "
              f"outer {v['outer']:.3f}  boundary {v['boundary']:.3f} {unit}  boxes {pv.stats.boxes}", flush=True)
        if args.plots:
            from certify.plots import plot_map

            os.makedirs(args.plots, exist_ok=True)
            plot_map(res, os.path.join(args.plots, f"table5-run{k}.png"), robot)
    meta = {"date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "machine": platform.platform(), "python": platform.python_version(), "cpus": os.cpu_count(),
            "backend": args.backend, "jobs": args.jobs,
            "published_machine": "laptop Core i7 1.6 GHz, MATLAB + INTLAB (Khalilpour et al. 2012, Table 5)"}
    out = {"meta": meta, "runs": rows}
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2))
    md = ["| # | run | eps | area (m²) or volume (m³) | time (s) | published (s) | inner / outer / boundary | boxes |",
          "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        a = r["areas"]
        size = f"{r['area_m2']:g} m²" if "area_m2" in r else f"{r['volume_m3']:g} m³"
        pub = r["published_s"] if r["published_s"] is not None else "-"
        md.append(f"| {r['run']} | {r['label']} | {r['eps']} | {size} | {r['wall_s']:.2f} | "
                  f"{pub} | {a['inner']:.3f} / {a['outer']:.3f} / {a['boundary']:.3f} | "
                  f"{r['boxes_classified']} |")
    Path(os.path.splitext(args.out)[0] + ".md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
