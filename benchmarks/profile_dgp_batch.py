#!/usr/bin/env python
"""Where a DGP batch goes: the contractor of Berti's Example 1, all taut, on its largest batch.

Solves ``berti2012-ex1`` all taut (tensions in [0, 2], the DGP configuration) once, keeps the
batches the contractor ``HC4 & CtcEquilibrium & quadratic Krawczyk`` receives, and times each
part on the largest one: CPU seconds, the minimum of ``--repeat`` runs (one BLAS thread), with
the number of boxes left alive after each part; in a tree with the compiled HC4 also HC4 alone
with each kernel (``hc4_kernels``: CPU, the compiled kernel's first call, bit-identical or not). It imports whatever ``intervalcdpr`` and
``solvers`` are on the path (it does not add its own tree), so ``bench_dgp.py --only versus
--cases berti-batch`` runs it with the package of this tree and of a baseline tree::

    PYTHONPATH=. python benchmarks/profile_dgp_batch.py --out /tmp/batch.json
"""
from __future__ import annotations

import argparse
import json
import os
import time

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

import intervalcdpr.contractors as _ctc  # noqa: E402
from intervalcdpr.robot import load_robot  # noqa: E402
from solvers.dgp import solve_dgp  # noqa: E402
from solvers.equilibrium import dgp_contractor  # noqa: E402
from solvers.formulation import build  # noqa: E402


def captured_batches(robot) -> list[tuple[np.ndarray, np.ndarray]]:
    """The batches the DGP contractor (a composition of 3 or more parts) receives in one solve."""
    seen = []
    original = _ctc.CtcCompo.contract

    def keep(self, lo, hi):
        if len(self.parts) >= 3:
            seen.append((np.array(lo), np.array(hi)))
        return original(self, lo, hi)

    _ctc.CtcCompo.contract = keep
    try:
        res = solve_dgp(robot, taut=[(0, 1, 2)])
    finally:
        _ctc.CtcCompo.contract = original
    return seen, res.stats["boxes"]


def hc4_kernels(form, lo, hi, max_passes: int, repeat: int) -> dict:
    """HC4 on one batch with each kernel: CPU ms (the minimum of ``repeat`` runs, interleaved; the
    compiled kernel was loaded by the search before) and whether the two gave the same floats bit
    for bit."""
    hc4 = {k: _ctc.CtcHC4(form.system, max_passes=max_passes, kernel=k) for k in _ctc.HC4_KERNELS}
    best = {k: np.inf for k in hc4}
    got = {}
    for _ in range(repeat):
        for k, h in hc4.items():
            t0 = time.process_time()
            got[k] = h.contract(lo, hi)
            best[k] = min(best[k], time.process_time() - t0)
    (alo, ahi), (blo, bhi) = got["compiled"], got["numpy"]
    same = bool(np.array_equal(alo.view(np.int64), blo.view(np.int64)) and np.array_equal(ahi.view(np.int64), bhi.view(np.int64)))
    return {"runs": hc4["compiled"].runs, "boxes": len(lo), "cpu_ms": {k: 1e3 * v for k, v in best.items()},
            "numpy_over_compiled": best["numpy"] / best["compiled"], "bit_identical": same, "alive_after": int(np.sum(~np.any(alo > ahi, axis=1)))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    robot = load_robot("berti2012-ex1")
    batches, boxes = captured_batches(robot)
    lo, hi = max(batches, key=lambda b: len(b[0]))
    form = build(robot, robot.lengths(), [0, 1, 2], (0, 2))
    parts = dgp_contractor(form).parts
    rows, x = [], (lo, hi)
    for p in parts:
        best = np.inf
        for _ in range(args.repeat):
            t0 = time.process_time()
            y = p.contract(*x)
            best = min(best, time.process_time() - t0)
        rows.append({"part": type(p).__name__, "cpu_ms": 1e3 * best,
                     "alive_after": int(np.sum(~np.any(y[0] > y[1], axis=1)))})
        x = y
    doc = {"search_boxes": boxes, "batches": len(batches), "largest_batch": len(lo),
           "batch_sizes": [len(b[0]) for b in batches], "parts": rows,
           "total_ms": sum(r["cpu_ms"] for r in rows)}
    if hasattr(_ctc, "HC4_KERNELS"):        # a tree with the compiled HC4 (intervalcdpr.compiled)
        doc["hc4_kernels"] = hc4_kernels(form, lo, hi, parts[0].max_passes, args.repeat)
    with open(args.out, "w") as f:
        json.dump(doc, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
