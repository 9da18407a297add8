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

The published times are MATLAB + INTLAB on a laptop Core i7 at 1.6 GHz; ours are wall-clock seconds of
``certify.sensitivity.sensitivity_map`` (serial backend unless ``--backend``), on whatever this machine is.
Different robots' geometry (assumed anchor placements) and a different paver make the box counts
incomparable; the table is a sanity check of scale, not a like-for-like race.

Run::

    python benchmarks/bench_sensitivity.py                      # writes benchmarks/results/sensitivity.{json,md}
    python benchmarks/bench_sensitivity.py --only 1 7 --out /tmp/s.json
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
]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", type=int, nargs="*", help="run numbers 1..7 (default all)")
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
        dom = (np.array([-half, -half]), np.array([half, half]))
        t0 = time.perf_counter()
        c0 = time.process_time()
        res = sensitivity_map(robot, phi, index, norm, sd, dom, eps, controllable=ctrl,
                              backend=args.backend, n_jobs=args.jobs)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        pv = res.paving
        v, c = pv.volumes(), pv.counts()
        row = {"run": k, "label": label, "robot": name, "phi_deg": phi, "index": index, "norm": norm,
               "sigma_d": sd, "eps": eps, "area_m2": (2 * half) ** 2, "controllable": ctrl,
               "wall_s": wall, "cpu_s": cpu, "published_s": pub, "complete": pv.complete,
               "boxes_classified": pv.stats.boxes, "counts": c, "areas": v}
        rows.append(row)
        print(f"{k}. {label:36s} {wall:7.2f} s (published {pub} s)  inner {v['inner']:.3f}  outer {v['outer']:.3f}  "
              f"boundary {v['boundary']:.3f} m^2  boxes {pv.stats.boxes}", flush=True)
        if args.plots:
            from certify.sensitivity import plot_map

            os.makedirs(args.plots, exist_ok=True)
            plot_map(res, os.path.join(args.plots, f"table5-run{k}.png"), robot)
    meta = {"date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "machine": platform.platform(), "python": platform.python_version(), "cpus": os.cpu_count(),
            "backend": args.backend, "jobs": args.jobs,
            "published_machine": "laptop Core i7 1.6 GHz, MATLAB + INTLAB (Khalilpour et al. 2012, Table 5)"}
    out = {"meta": meta, "runs": rows}
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2))
    md = ["| # | run | eps | area (m²) | time (s) | published (s) | inner / outer / boundary (m²) | boxes |",
          "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        a = r["areas"]
        md.append(f"| {r['run']} | {r['label']} | {r['eps']} | {r['area_m2']:g} | {r['wall_s']:.2f} | "
                  f"{r['published_s']} | {a['inner']:.3f} / {a['outer']:.3f} / {a['boundary']:.3f} | "
                  f"{r['boxes_classified']} |")
    Path(os.path.splitext(args.out)[0] + ".md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
