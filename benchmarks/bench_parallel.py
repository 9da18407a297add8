#!/usr/bin/env python
"""Parallel speedup of a chunked paving: serial vs joblib/loky (2 workers) vs Dask (LocalCluster, 2 workers).

Workload (a PaveJob run with ``intervalcdpr.parallel.run``): the wrench-feasible
workspace of a point mass hung from the three cables of ``berti2012-ex1``
(anchors A1 = (0, 0, 0), A2 = (10, 0, 0), A3 = (0, 12, 0), z along the unit load
F = (0, 0, 1)). A position P is in the set when

* every cable length is within limits:  2 <= |P - A_i| <= rho_i  (rho = 7.5, 10, 9.5);
* the equilibrium sum_i t_i (A_i - P)/|A_i - P| + F = 0 has tensions 0 <= t_i <= 2
  (t_i = |A_i - P| w_i with w = -[A_1 - P, A_2 - P, A_3 - P]^-1 F, solved by sympy).

The classifier evaluates these six functions with ``System.eval_monotone`` (natural
extension sharpened by monotonicity, which also evaluates the interval Jacobian),
INNER if all six are proven within bounds on the box, OUTER if one is proven out.
Domain [-0.5, 10.5] x [-0.5, 12.5] x [0.05, 7.6], ``eps`` 0.045 by default (549 098
boxes, about 30 s CPU serial; the bisection is relative and cyclic, so eps acts
in discrete steps: 0.06 and 0.1 give the same 150 416-box paving).

Each backend runs the same job with the same chunk tree (``--chunk-boxes``,
fanout 4, 8 initial chunks). Before timing, each parallel backend gets a small
warm-up run (worker start-up and imports are reported separately, not in the
timed run). The Dask cluster is ``distributed.LocalCluster(n_workers=2,
threads_per_worker=1)`` started by this script. The script checks (and asserts,
after writing the JSON) that the three pavings are identical: every array of
``Paving.arrays()``, the status and the box count.

Run::

    python benchmarks/bench_parallel.py                       # writes benchmarks/results/parallel.json
    python benchmarks/bench_parallel.py --eps 0.2             # a quick (few seconds) check
    python benchmarks/bench_parallel.py --backends serial loky
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

from intervalcdpr.blas import limit_threads_before_numpy

# one BLAS thread in this process (its serial runs), as the command line and the workers have: with
# OpenBLAS unpinned, the serial run's process spent 19.9 s of CPU for its chunks' 16.6 s (its
# second BLAS thread), and took the second core from the other processes
limit_threads_before_numpy()

import numpy as np  # noqa: E402
import sympy as sp  # noqa: E402

HERE = Path(__file__).resolve().parent

from intervalcdpr.expr import System  # noqa: E402
from intervalcdpr.parallel import PaveJob, RunProgress, run  # noqa: E402
from intervalcdpr.paver import ConstraintClassifier, Paver  # noqa: E402
from intervalcdpr.robot import load_robot  # noqa: E402
from _env import environment, git_commit  # noqa: E402  (benchmarks/ is on sys.path)

DOMAIN_LO = np.array([-0.5, -0.5, 0.05])
DOMAIN_HI = np.array([10.5, 12.5, 7.6])
RHO_MIN = 2.0
T_MAX = 2.0


def workspace_problem():
    """(System, lower bounds, upper bounds, description) of the point-mass wrench-feasible workspace."""
    robot = load_robot("berti2012-ex1")
    x, y, z = sp.symbols("x y z")
    P = sp.Matrix([x, y, z])
    A = [sp.Matrix(c.base) for c in robot.cables]
    rho = [c.length for c in robot.cables]
    F = sp.Matrix(robot.force)
    U = sp.Matrix.hstack(*[a - P for a in A])
    w = [sp.factor(sp.simplify(e)) for e in U.LUsolve(-F)]      # t_i / |A_i - P|
    d2 = [sp.expand((a - P).dot(a - P)) for a in A]
    exprs = d2 + [sp.sqrt(d2[i]) * w[i] for i in range(3)]
    lo = [RHO_MIN ** 2] * 3 + [0.0] * 3
    hi = [float(r) ** 2 for r in rho] + [T_MAX] * 3
    S = System(exprs, [x, y, z])
    desc = {"functions": [str(e) for e in exprs], "lower": lo, "upper": hi}
    return S, np.array(lo), np.array(hi), desc


def make_job(eps: float) -> TimedPaveJob:
    S, lo, hi, desc = workspace_problem()
    S.jac_nodes        # build the Jacobian nodes once, before the job is pickled
    fp = f"point-mass wrench-feasible workspace berti2012-ex1 rho_min={RHO_MIN} t_max={T_MAX} eval_monotone"
    return TimedPaveJob(Paver(ConstraintClassifier(S, lo, hi, form="monotone"), eps=eps), fingerprint=fp)


class TimedPaveJob(PaveJob):
    """:class:`PaveJob` that also records, per chunk, the worker pid, start time, wall and CPU seconds.

    The timings travel with the chunk output and are stripped before
    :meth:`PaveJob.merge`, so the paving (and the job fingerprint) are those of
    the plain PaveJob. They tell a starved pool (gaps between chunks) from CPU
    contention with other processes (chunk CPU time well below its wall time).
    """

    def run_chunk(self, lo, hi, w0, max_boxes, *args, **kwargs):
        c0, t0, th0, os0 = time.process_time(), time.time(), time.thread_time(), os.times()
        out = super().run_chunk(lo, hi, w0, max_boxes, *args, **kwargs)
        os1 = os.times()
        # cpu: the whole worker process (its other threads too); thread: the chunk's own thread
        # bytes of the arrays the chunk sends back to the parent (inner/outer/boundary boxes, leftover)
        sent = sum(a.nbytes for a in out.partial[:6]) + out.remaining_lo.nbytes + out.remaining_hi.nbytes
        timing = {"pid": os.getpid(), "start": t0, "wall": time.time() - t0, "cpu": time.process_time() - c0,
                  "thread": time.thread_time() - th0, "sys": os1.system - os0.system, "boxes": out.boxes,
                  "bytes": sent}
        return dataclasses.replace(out, partial=(out.partial, timing))

    def merge(self, outputs, unexplored_lo, unexplored_hi, budget_stopped):
        self.timings = [o.partial[1] for o in outputs]
        plain = [dataclasses.replace(o, partial=o.partial[0]) for o in outputs]
        t = time.process_time()
        res = super().merge(plain, unexplored_lo, unexplored_hi, budget_stopped)
        self.merge_cpu = time.process_time() - t        # the parent's final merge (CPU seconds)
        return res


def timed_run(job: TimedPaveJob, run_kw: dict, workers: int, **backend) -> dict:
    progress: list[RunProgress] = []
    c0, w0, t0 = time.process_time(), time.perf_counter(), time.time()
    res = run(job, DOMAIN_LO, DOMAIN_HI, progress=progress.append, **run_kw, **backend)
    wall = time.perf_counter() - w0
    cpu_main = time.process_time() - c0
    tm = job.timings
    chunk_wall = sum(t["wall"] for t in tm)
    chunk_cpu = sum(t["cpu"] for t in tm)
    chunk_thread = sum(t["thread"] for t in tm)
    chunk_sys = sum(t["sys"] for t in tm)
    last = progress[-1] if progress else None
    return {"result": res, "wall_s": wall, "cpu_main_s": cpu_main,
            "chunk_cpu_s": chunk_cpu, "chunk_wall_s": chunk_wall,
            # CPU of the chunks' own threads, and the system part of the process CPU (page faults...)
            "chunk_thread_cpu_s": chunk_thread, "chunk_sys_s": chunk_sys,
            # CPU share the chunks got while running (< 1: other processes took the cores)
            "chunk_cpu_over_wall": chunk_cpu / chunk_wall if chunk_wall else None,
            # fraction of workers x run time spent inside chunks (< 1: idle workers, overheads)
            "worker_busy_fraction": chunk_wall / (workers * wall) if wall else None,
            "worker_pids": sorted({t["pid"] for t in tm}),
            # what the chunks send back to the parent, and the parent's final merge
            "result_bytes": sum(t["bytes"] for t in tm), "merge_cpu_s": job.merge_cpu,
            "boxes": res.stats.boxes, "chunks": last.chunks_done if last else 0,
            "chunk_timings": [{"pid": t["pid"], "start_s": round(t["start"] - t0, 4), "wall_s": round(t["wall"], 4),
                               "cpu_s": round(t["cpu"], 4), "boxes": t["boxes"]} for t in tm]}


def same_paving(a, b) -> tuple[bool, list[str]]:
    diffs = []
    if a.status is not b.status:
        diffs.append("status")
    aa, ba = a.arrays(), b.arrays()
    for k in aa:
        if aa[k].shape != ba[k].shape or not np.array_equal(aa[k], ba[k]):
            diffs.append(k)
    if a.stats.boxes != b.stats.boxes or a.stats.bisections != b.stats.bisections:
        diffs.append("stats.boxes/bisections")
    return not diffs, diffs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--eps", type=float, default=0.045)
    ap.add_argument("--chunk-boxes", type=int, default=4000)
    ap.add_argument("--fanout", type=int, default=4)
    ap.add_argument("--initial-chunks", type=int, default=8)
    ap.add_argument("--n-jobs", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=1,
                    help="rounds of serial, loky, dask (interleaved); the table shows each backend's fastest run")
    ap.add_argument("--backends", nargs="+", default=["serial", "loky", "dask"], choices=["serial", "loky", "dask"])
    ap.add_argument("--out", type=Path, default=HERE / "results" / "parallel.json")
    args = ap.parse_args(argv)
    if "serial" not in args.backends:
        ap.error("the serial backend is the reference: keep it in --backends")

    env = environment(("joblib", "distributed", "dask", "cloudpickle"))
    job = make_job(args.eps)
    run_kw = dict(chunk_boxes=args.chunk_boxes, fanout=args.fanout, initial_chunks=args.initial_chunks)
    warm_kw = dict(chunk_boxes=200, fanout=args.fanout, initial_chunks=4)
    warm_job = make_job(1.0)
    runs: dict[str, list[dict]] = {be: [] for be in args.backends}
    startup: dict[str, float] = {}
    cluster = client = None
    ref = None
    try:
        for rep in range(args.repeats):
            for be in args.backends:
                print(f"round {rep + 1}/{args.repeats}: {be} ...", file=sys.stderr, flush=True)
                if be == "serial":
                    r = timed_run(job, run_kw, 1, backend="serial")
                elif be == "loky":
                    if be not in startup:     # start the reusable executor's workers (and their imports)
                        t = time.perf_counter()
                        run(warm_job, DOMAIN_LO, DOMAIN_HI, backend="loky", n_jobs=args.n_jobs, **warm_kw)
                        startup[be] = time.perf_counter() - t
                    r = timed_run(job, run_kw, args.n_jobs, backend="loky", n_jobs=args.n_jobs)
                else:
                    if client is None:
                        from distributed import Client, LocalCluster

                        t = time.perf_counter()
                        cluster = LocalCluster(n_workers=args.n_jobs, threads_per_worker=1, processes=True,
                                               dashboard_address=None)
                        client = Client(cluster)
                        run(warm_job, DOMAIN_LO, DOMAIN_HI, backend="dask", client=client, **warm_kw)
                        startup[be] = time.perf_counter() - t
                    r = timed_run(job, run_kw, args.n_jobs, backend="dask", client=client)
                if ref is None:
                    ref = r["result"]
                ok, diffs = same_paving(ref, r["result"])
                r["identical_to_serial"], r["differences"] = ok, diffs
                r["round"] = rep + 1
                r.pop("result")      # keep memory flat: only the reference paving is kept
                runs[be].append(r)
                print(f"  {be}: {r['wall_s']:.2f} s wall, chunk CPU {r['chunk_cpu_s']:.2f} s (thread "
                      f"{r['chunk_thread_cpu_s']:.2f} s, sys {r['chunk_sys_s']:.2f} s), "
                      f"{r['boxes']} boxes, {r['chunks']} chunks, "
                      f"identical to serial: {ok}", file=sys.stderr, flush=True)
    finally:
        if "loky" in startup:
            from joblib.externals.loky import get_reusable_executor

            get_reusable_executor(max_workers=args.n_jobs).shutdown(wait=True)
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()

    best = {be: min(rs, key=lambda r: r["wall_s"]) for be, rs in runs.items()}
    identical = {be: all(r["identical_to_serial"] for r in rs) for be, rs in runs.items()}
    all_same = all(identical.values())
    t_ser = best["serial"]["wall_s"]

    # ---- Markdown
    counts = ref.counts()
    vols = ref.volumes()
    print(f"\n### Chunked paving: point-mass wrench-feasible workspace (berti2012-ex1 anchors), eps = {args.eps}\n")
    print(f"chunk_boxes = {args.chunk_boxes}, fanout = {args.fanout}, initial_chunks = {args.initial_chunks}; "
          f"paving: {counts['inner']} inner / {counts['outer']} outer / {counts['boundary']} boundary boxes, "
          f"inner volume {vols['inner']:.3f}, boundary volume {vols['boundary']:.3f}; "
          f"load average at start {[round(v, 2) for v in env['loadavg_at_start']]}; "
          f"best of {args.repeats} interleaved round(s)\n")
    print("| backend | workers | wall s | speedup vs serial | boxes | chunks | boxes/s (wall) | CPU s main proc "
          "| CPU s in chunks | chunk CPU/wall | worker busy | start-up s (untimed) | identical to serial |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|:---:|")
    for be, r in best.items():
        workers = 1 if be == "serial" else args.n_jobs
        print(f"| {be} | {workers} | {r['wall_s']:.2f} | {t_ser / r['wall_s']:.2f}x | {r['boxes']:,} | {r['chunks']} "
              f"| {r['boxes'] / r['wall_s']:,.0f} | {r['cpu_main_s']:.1f} | {r['chunk_cpu_s']:.1f} "
              f"| {r['chunk_cpu_over_wall']:.2f} | {100 * r['worker_busy_fraction']:.0f}% "
              f"| {startup.get(be, 0.0):.1f} | {'yes' if identical[be] else 'NO'} |")
    print("\n`CPU s in chunks`: CPU time summed over chunks (in the worker processes); `chunk CPU/wall`: CPU share the "
          "chunks got while running (< 1 means other processes held the cores); `worker busy`: time inside chunks / "
          "(workers x wall) (< 1 means idle workers or transport/merge overhead).")
    if args.repeats > 1:
        print("\nall runs, wall s (CPU s in chunks): " + "; ".join(
            f"{be}: " + ", ".join(f"{r['wall_s']:.2f} ({r['chunk_cpu_s']:.1f})" for r in rs) for be, rs in runs.items()))
    summary = {}
    if "loky" in best:
        summary["serial_over_loky"] = t_ser / best["loky"]["wall_s"]
        print(f"\nserial / loky = {summary['serial_over_loky']:.2f}x "
              f"(goal >= 1.8x: {'met' if summary['serial_over_loky'] >= 1.8 else 'NOT met'})")
    if "dask" in best:
        summary["serial_over_dask"] = t_ser / best["dask"]["wall_s"]
        print(f"serial / dask = {summary['serial_over_dask']:.2f}x")
    # an estimate, not a measurement: the wall time each run would have taken had its processes had
    # the cores to themselves (same CPU work, CPU share 1), i.e. wall x chunk CPU/wall
    dedicated = {be: r["wall_s"] * r["chunk_cpu_over_wall"] for be, r in best.items()}
    summary["estimated_speedup_with_dedicated_cores"] = {be: dedicated["serial"] / v for be, v in dedicated.items()}
    if len(best) > 1:
        print("estimate (not measured) with the cores to themselves (wall x chunk CPU/wall): "
              + ", ".join(f"serial / {be} = {dedicated['serial'] / v:.2f}x" for be, v in dedicated.items()
                          if be != "serial"))
    if "loky" in best and "dask" in best:
        summary["dask_overhead_vs_loky"] = best["dask"]["wall_s"] / best["loky"]["wall_s"] - 1.0
        print(f"Dask overhead vs loky: {100 * summary['dask_overhead_vs_loky']:+.1f}% wall time")
    print(f"results identical across backends ({', '.join(runs)}; every run): {'YES' if all_same else 'NO'}"
          + ("" if all_same else " " + json.dumps({be: [r["differences"] for r in rs] for be, rs in runs.items()})))

    out = {"benchmark": "parallel: chunked PaveJob, serial vs loky vs dask",
           "workload": {"problem": workspace_problem()[3], "domain": [DOMAIN_LO.tolist(), DOMAIN_HI.tolist()],
                        "eps": args.eps, "classifier": "System.eval_monotone", "paver_batch": job.paver.batch},
           "settings": {**run_kw, "n_jobs": args.n_jobs, "repeats": args.repeats,
                        "dask": "LocalCluster(n_workers=n_jobs, threads_per_worker=1, processes=True)",
                        "warm_up": {"eps": 1.0, **warm_kw}},
           "environment": env, "git_commit_at_end": git_commit(), "loadavg_at_end": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
           "paving": ref.summary(),
           "startup_s": startup,
           "best": {be: {k: v for k, v in r.items() if k != "chunk_timings"} for be, r in best.items()},
           "runs": runs,
           "summary": summary, "identical": identical, "all_identical": all_same}
    if out["git_commit_at_end"] != env["git_commit"]:
        print(f"\nwarning: the repository moved from {env['git_commit']} to {out['git_commit_at_end']} during the run "
              "(worker processes may have imported the newer code)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1, default=float))
    print(f"\nwrote {args.out}")
    assert all_same, "backends disagree (see above)"
    return 0


if __name__ == "__main__":
    sys.exit(main())
