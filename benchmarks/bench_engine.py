#!/usr/bin/env python
"""Engine throughput: one HC4 pass then the Krawczyk test on the R1 system of Berti et al.

System: ``solvers.formulation.build(load_robot("berti2012-ex1"), tension=(0, 2))``
(12 equations, 12 unknowns x1 y1 z1 x2 y2 z2 x3 y3 z3 tau1 tau2 tau3).

Pipeline timed, per batch of boxes ``(lo, hi)`` of shape (N, 12)::

    clo, chi = CtcHC4(system).contract(lo, hi)      # default settings (ratio 0.1, max_passes 30)
    res = krawczyk(system, clo, chi)

Two box sets, each for N = 1, 100, 10 000:

* ``random``: centres uniform in the search box, widths 1e-3 x the search-box widths;
* ``near-solution``: centred at the 6 known solutions (cycled), width 1e-4 in every
  coordinate, so that Krawczyk certifies most of them UNIQUE.

Two ways of feeding the same N boxes:

* ``batch``: one call on the (N, 12) batch;
* ``one-box``: N calls on (1, 12) batches. For N > ``--single-sample`` (default 300)
  only the first ``--single-sample`` boxes are timed and the per-box time is
  extrapolated to N (marked ``*`` in the table).

By default Krawczyk gets the whole contracted batch, including the boxes HC4
emptied (it reports them UNKNOWN, not valid); ``--skip-empty`` gives it only the
live boxes, as ``Solver`` does.

Each measurement is the best of ``--repeats`` (default 3) runs, in CPU time
(``time.process_time``) and wall time (``time.perf_counter``). The ratio
reported is per-box speed batch / one-box (CPU time). The project goal is >= 20x at N = 10^4.

Run::

    python benchmarks/bench_engine.py                 # writes benchmarks/results/engine.json
    python benchmarks/bench_engine.py --sizes 1 100 --repeats 2 --out /tmp/e.json
    python benchmarks/bench_engine.py --profile       # also cProfile the one-box and batch paths at N = 10^4
"""
from __future__ import annotations

import argparse
import cProfile
import io
import json
import pstats
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))          # for ``solvers`` when run from anywhere

from intervalcdpr.contractors import CtcHC4, empty_rows  # noqa: E402
from intervalcdpr.krawczyk import KrawczykResult, Verdict, krawczyk  # noqa: E402
from intervalcdpr.robot import load_robot  # noqa: E402
from solvers.formulation import build  # noqa: E402
from _env import environment, git_commit  # noqa: E402  (benchmarks/ is on sys.path)

EXPECTED = Path("/work/shared/cases/berti2012-ex1.expected.json")
#: copy of ``solutions_checked_exact_geometry_4_decimals`` (used if the file above is missing)
SOLUTIONS_FALLBACK = [
    [1.6819, 3.6743, 6.3183, 2.7999, 4.1263, 5.5797, 1.9332, 5.0604, 6.1931, 0.5459, 0.3255, 0.55],
    [1.3789, 4.4816, 5.8535, 2.6228, 3.9047, 5.5073, 1.5353, 3.8343, 4.6059, 0.6843, 0.3051, 0.6144],
    [2.7866, 4.9954, 4.8508, 3.5108, 6.1514, 4.4777, 4.1995, 4.959, 4.7999, 0.2886, 0.7868, 0.9124],
    [3.5151, 4.0628, 5.2334, 2.4751, 3.2441, 5.7316, 2.2597, 4.6303, 5.5526, 0.5261, 0.5114, 0.5813],
    [3.6028, 5.3289, 3.8565, 2.2335, 4.9756, 3.8632, 3.224, 3.9676, 3.9162, 0.5899, 0.7828, 0.9564],
    [1.3442, 3.4708, 6.5113, 2.3969, 3.3292, 5.5776, 1.3594, 4.2598, 5.3377, 0.6759, 0.2509, 0.4864],
]


def load_solutions(path: Path) -> tuple[np.ndarray, str]:
    if path.exists():
        data = json.loads(path.read_text())
        return np.array(data["solutions_checked_exact_geometry_4_decimals"], dtype=float), str(path)
    return np.array(SOLUTIONS_FALLBACK, dtype=float), "embedded copy (file not found)"


def make_boxes(kind: str, n: int, lo: np.ndarray, hi: np.ndarray, sols: np.ndarray, rng) -> tuple:
    w = hi - lo
    if kind == "random":
        c = lo + rng.random((n, lo.size)) * w
        r = 0.5e-3 * w
    elif kind == "near-solution":
        c = sols[np.arange(n) % len(sols)]
        r = np.full(lo.size, 0.5e-4)
    else:
        raise ValueError(kind)
    return c - r, c + r


class Pipeline:
    """HC4 then Krawczyk; with ``skip_empty`` Krawczyk only sees the boxes HC4 left non-empty (as the Solver does)."""

    def __init__(self, system, skip_empty: bool = False):
        self.system = system
        self.hc4 = CtcHC4(system)
        self.skip_empty = skip_empty

    def __call__(self, lo, hi):
        with np.errstate(all="ignore"):
            clo, chi = self.hc4.contract(lo, hi)
            if not self.skip_empty:
                return clo, chi, krawczyk(self.system, clo, chi)
            live = np.flatnonzero(~empty_rows(clo, chi))
            n, d = clo.shape
            res = KrawczykResult(np.full((n, d), np.nan), np.full((n, d), np.nan),
                                 np.full(n, Verdict.UNKNOWN, dtype=np.int8), np.zeros(n, dtype=bool))
            if live.size:
                r = krawczyk(self.system, clo[live], chi[live])
                res.k_lo[live], res.k_hi[live], res.verdict[live], res.valid[live] = r.k_lo, r.k_hi, r.verdict, r.valid
        return clo, chi, res


def best_of(fn, repeats: int) -> tuple[float, float]:
    """(best CPU seconds, best wall seconds) of ``repeats`` calls of ``fn``."""
    cpu, wall = [], []
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return min(cpu), min(wall)


def verdict_counts(clo, chi, res) -> dict:
    emptied = empty_rows(clo, chi)
    v = res.verdict
    return {"hc4_emptied": int(emptied.sum()),
            "krawczyk_unique": int(np.sum(v == Verdict.UNIQUE)),
            "krawczyk_empty": int(np.sum(v == Verdict.EMPTY)),
            "unknown_nonempty": int(np.sum((v == Verdict.UNKNOWN) & ~emptied))}


def bench_one(pipe: Pipeline, lo, hi, repeats: int, single_sample: int) -> dict:
    n = len(lo)
    # ---- batch path
    out = {}

    def run_batch():
        out["r"] = pipe(lo, hi)

    b_cpu, b_wall = best_of(run_batch, repeats)
    clo, chi, res = out["r"]
    counts = verdict_counts(clo, chi, res)
    # ---- one-box path on (a subset of) the same boxes
    m = min(n, single_sample)
    singles = {}

    def run_single():
        vs = np.empty(m, dtype=np.int8)
        outs_lo = np.empty((m, lo.shape[1]))
        outs_hi = np.empty((m, lo.shape[1]))
        for i in range(m):
            a, b, r = pipe(lo[i:i + 1], hi[i:i + 1])
            vs[i] = r.verdict[0]
            outs_lo[i], outs_hi[i] = a[0], b[0]
        singles["v"], singles["lo"], singles["hi"] = vs, outs_lo, outs_hi

    s_cpu, s_wall = best_of(run_single, repeats)
    # the two paths must agree box by box (rows of a batch are independent)
    same = bool(np.array_equal(singles["v"], res.verdict[:m])
                and np.array_equal(singles["lo"], clo[:m], equal_nan=True)
                and np.array_equal(singles["hi"], chi[:m], equal_nan=True))
    per_box_batch_cpu = b_cpu / n
    per_box_single_cpu = s_cpu / m
    return {
        "N": n,
        "batch": {"cpu_s": b_cpu, "wall_s": b_wall, "boxes_per_s_cpu": n / b_cpu if b_cpu else None,
                  "boxes_per_s_wall": n / b_wall if b_wall else None},
        "one_box": {"timed_boxes": m, "extrapolated": m < n, "cpu_s_timed": s_cpu, "wall_s_timed": s_wall,
                    "cpu_s_for_N": per_box_single_cpu * n, "wall_s_for_N": s_wall / m * n,
                    "boxes_per_s_cpu": m / s_cpu if s_cpu else None,
                    "boxes_per_s_wall": m / s_wall if s_wall else None},
        "ratio_batch_vs_one_box_cpu": per_box_single_cpu / per_box_batch_cpu if per_box_batch_cpu else None,
        "ratio_batch_vs_one_box_wall": (s_wall / m) / (b_wall / n) if b_wall else None,
        "counts": counts,
        "one_box_matches_batch": same,
    }


def profile(pipe: Pipeline, lo, hi, single: int, top: int = 25) -> dict:
    """cProfile text for the batch path on all boxes and the one-box path on ``single`` boxes."""
    texts = {}
    for name, fn in (("batch", lambda: pipe(lo, hi)),
                     ("one_box", lambda: [pipe(lo[i:i + 1], hi[i:i + 1]) for i in range(single)])):
        pr = cProfile.Profile()
        pr.enable()
        fn()
        pr.disable()
        s = io.StringIO()
        pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(top)
        texts[name] = s.getvalue()
    return texts


def fmt_rate(x):
    return "-" if x is None else f"{x:,.0f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 100, 10_000])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--single-sample", type=int, default=300,
                    help="at most this many one-box calls are timed per size (default 300)")
    ap.add_argument("--seed", type=int, default=20240601)
    ap.add_argument("--expected", type=Path, default=EXPECTED)
    ap.add_argument("--out", type=Path, default=HERE / "results" / "engine.json")
    ap.add_argument("--skip-empty", action="store_true",
                    help="run Krawczyk only on the boxes HC4 did not empty (default: on the whole batch)")
    ap.add_argument("--profile", action="store_true", help="cProfile both paths at the largest N (random boxes)")
    args = ap.parse_args(argv)

    env = environment(())
    t = time.perf_counter()
    F = build(load_robot("berti2012-ex1"), tension=(0, 2))
    S = F.system
    build_s = time.perf_counter() - t
    sols, sol_src = load_solutions(args.expected)
    pipe = Pipeline(S, skip_empty=args.skip_empty)
    # warm-up: builds the Jacobian nodes and the tape plans (not part of the throughput)
    t = time.perf_counter()
    wlo, whi = make_boxes("near-solution", 6, F.lo, F.hi, sols, np.random.default_rng(0))
    pipe(wlo, whi)
    pipe(wlo[:1], whi[:1])
    warm_s = time.perf_counter() - t

    rows = []
    for kind in ("random", "near-solution"):
        for n in args.sizes:
            rng = np.random.default_rng([args.seed, n, 0 if kind == "random" else 1])
            lo, hi = make_boxes(kind, n, F.lo, F.hi, sols, rng)
            r = bench_one(pipe, lo, hi, args.repeats, args.single_sample)
            r["boxes"] = kind
            rows.append(r)
            print(f"  {kind:13s} N={n:>6}: batch {r['batch']['cpu_s']:.4f} s CPU, one-box "
                  f"{r['one_box']['cpu_s_timed']:.4f} s CPU for {r['one_box']['timed_boxes']} boxes",
                  file=sys.stderr, flush=True)

    prof = None
    if args.profile:
        n = max(args.sizes)
        rng = np.random.default_rng([args.seed, n, 0])
        lo, hi = make_boxes("random", n, F.lo, F.hi, sols, rng)
        prof = profile(pipe, lo, hi, min(n, args.single_sample))

    # ---- Markdown
    print(f"\n### HC4 (default) + Krawczyk on R1 (berti2012-ex1, {S.nvars} unknowns, {len(S.tape)} tape nodes)\n")
    print(f"best of {args.repeats}; CPU = time.process_time, wall = time.perf_counter; Krawczyk run on "
          f"{'the boxes HC4 left non-empty' if args.skip_empty else 'every box, including those HC4 emptied'}; "
          f"load average at start {env['loadavg_at_start']}\n")
    print("| boxes | N | batch CPU s | batch wall s | batch boxes/s (CPU) | one-box boxes/s (CPU) "
          "| one-box CPU s for N | ratio batch/one-box (CPU) | ratio (wall) "
          "| HC4 emptied | Krawczyk UNIQUE | Krawczyk EMPTY | unknown | one-box = batch |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|:---:|")
    for r in rows:
        star = "*" if r["one_box"]["extrapolated"] else ""
        c = r["counts"]
        print(f"| {r['boxes']} | {r['N']:,} | {r['batch']['cpu_s']:.4f} | {r['batch']['wall_s']:.4f} "
              f"| {fmt_rate(r['batch']['boxes_per_s_cpu'])} | {fmt_rate(r['one_box']['boxes_per_s_cpu'])}{star} "
              f"| {r['one_box']['cpu_s_for_N']:.3f}{star} | {r['ratio_batch_vs_one_box_cpu']:.1f}x{star} "
              f"| {r['ratio_batch_vs_one_box_wall']:.1f}x{star} "
              f"| {c['hc4_emptied']} | {c['krawczyk_unique']} | {c['krawczyk_empty']} | {c['unknown_nonempty']} "
              f"| {'yes' if r['one_box_matches_batch'] else 'NO'} |")
    if any(r["one_box"]["extrapolated"] for r in rows):
        print(f"\n`*` one-box path: {args.single_sample} single-box calls timed, per-box time extrapolated to N.")
    goal_rows = [r for r in rows if r["N"] == 10_000]
    for r in goal_rows:
        ok = r["ratio_batch_vs_one_box_cpu"] >= 20
        print(f"\nN = 10^4, {r['boxes']} boxes: batch is {r['ratio_batch_vs_one_box_cpu']:.1f}x faster per box "
              f"than one box at a time (CPU; goal >= 20x: {'met' if ok else 'NOT met'})")
    if prof:
        for name, text in prof.items():
            print(f"\n<details><summary>cProfile, {name} path</summary>\n\n```\n{text}```\n</details>")

    result = {"benchmark": "engine: HC4 (default settings) then Krawczyk on Berti R1",
              "system": repr(S), "search_box": {"lo": F.lo.tolist(), "hi": F.hi.tolist()},
              "solutions_source": sol_src, "build_s": build_s, "warmup_s": warm_s,
              "settings": {"sizes": args.sizes, "repeats": args.repeats, "single_sample": args.single_sample,
                           "seed": args.seed, "random_relative_width": 1e-3, "near_solution_width": 1e-4,
                           "hc4": repr(pipe.hc4), "krawczyk_on_emptied_boxes": not args.skip_empty},
              "environment": env, "git_commit_at_end": git_commit(), "results": rows}
    if result["git_commit_at_end"] != env["git_commit"]:
        print(f"\nwarning: the repository moved from {env['git_commit']} to {result['git_commit_at_end']} during the run "
              "(modules were imported at the start)")
    if prof:
        result["profile"] = prof
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
