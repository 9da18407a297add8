#!/usr/bin/env python
"""The ``dgp`` certificate of the issue's two robots: solve, solve with the cover tree, verify.

For ``berti2012-ex1`` (7 taut sets) and ``carricato2012-4cable`` (15 taut sets), each round runs,
in this process and one after the other (interleaved, so that the shared machine's drifting speed
affects the three alike):

* ``solve``: :func:`solvers.dgp.solve_dgp` as ``intervalcdpr dgp`` runs it (no certificate);
* ``record``: the same with ``record_tree=True`` (the cover trees and the certificate);
* ``verify``: :func:`certify.certificates.verify` of that certificate (the independent checker).

It records CPU seconds of each (``time.process_time``), the certificate's size as JSON, the
checker's verdict and report, and the ratios verify / solve and record / solve, into
``benchmarks/results/certificate.json`` and a Markdown table on stdout::

    python benchmarks/bench_certificate.py                    # both robots, 2 rounds
    python benchmarks/bench_certificate.py --only berti --rounds 3
    python benchmarks/bench_certificate.py --only carricato --rounds 1
    python benchmarks/bench_certificate.py --only carricato --rounds 1 --certificate car.json

The JSON is written after every round; the runs of a robot not run this time are kept from the
file (each robot's runs carry the environment they were measured in).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from _env import environment, speed_probe  # noqa: E402

ROBOTS = {"berti": "berti2012-ex1", "carricato": "carricato2012-4cable"}


def one_round(name: str, certificate: str | None = None) -> dict:
    """One round; with ``certificate`` (a file ``intervalcdpr dgp --certificate`` wrote for the
    robot) the recording is skipped and that file is verified (``record_cpu_s`` null)."""
    from certify.certificates import verify
    from intervalcdpr.robot import load_robot
    from solvers.dgp import solve_dgp

    robot = load_robot(name)
    t = time.process_time()
    plain = solve_dgp(robot)
    solve_s = time.process_time() - t
    if certificate is None:
        t = time.process_time()
        res = solve_dgp(robot, record_tree=True)
        record_s, boxes_recorded = time.process_time() - t, res.stats["boxes"]
        cert = json.loads(json.dumps(res.certificate))
    else:
        record_s, boxes_recorded = None, None
        cert = json.loads(Path(certificate).read_text())
    t = time.process_time()
    v = verify(cert)
    verify_s = time.process_time() - t
    return {"solve_cpu_s": solve_s, "record_cpu_s": record_s, "verify_cpu_s": verify_s,
            "boxes": plain.stats["boxes"], "boxes_recorded": boxes_recorded, "certificate_file": certificate,
            "equilibria": len(plain.equilibria), "complete": plain.complete,
            "certificate_bytes": len(json.dumps(cert, separators=(",", ":"))),
            "verified": v.ok, "report": v.lines,
            "verify_over_solve": verify_s / solve_s,
            "record_over_solve": None if record_s is None else record_s / solve_s}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", choices=sorted(ROBOTS), default=sorted(ROBOTS))
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--certificate", help="verify this certificate file instead of recording one (one robot)")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "certificate.json"))
    args = ap.parse_args()
    if args.certificate and len(args.only) != 1:
        ap.error("--certificate: name one robot with --only")
    path = Path(args.out)
    old = json.loads(path.read_text()) if path.exists() else {}
    env = {"environment": environment(), "speed_probe_ms_before": speed_probe()}
    out = {"runs": {k: v for k, v in old.get("runs", {}).items() if k not in args.only},
           "environments": {k: v for k, v in old.get("environments", {}).items() if k not in args.only}}
    for key in args.only:
        out["environments"][key] = env
    for r in range(args.rounds):
        for key in args.only:
            out["runs"].setdefault(key, []).append(one_round(ROBOTS[key], args.certificate))
            path.write_text(json.dumps(out, indent=1))
    for key in args.only:
        out["environments"][key] = dict(env, speed_probe_ms_after=speed_probe())
    path.write_text(json.dumps(out, indent=1))
    print("| robot | round | solve CPU s | with tree CPU s | verify CPU s | verify / solve | certificate | verified |")
    print("|---|---|---|---|---|---|---|---|")
    for key, runs in out["runs"].items():
        for k, run in enumerate(runs, 1):
            rec = "-" if run["record_cpu_s"] is None else f"{run['record_cpu_s']:.1f}"
            print(f"| {ROBOTS[key]} | {k} | {run['solve_cpu_s']:.1f} | {rec} | "
                  f"{run['verify_cpu_s']:.1f} | {run['verify_over_solve']:.2f} | "
                  f"{run['certificate_bytes'] / 1e6:.2f} MB | {run['verified']} |")
        print(f"\n{ROBOTS[key]}: " + runs[-1]["report"][-1])
    return 0


if __name__ == "__main__":
    sys.exit(main())
