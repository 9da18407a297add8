#!/usr/bin/env python
"""Parallel DGP: every taut set of a robot, serial against loky and Dask, with identical results.

Workload: ``solvers.dgp.solve_dgp`` of ``carricato2012-4cable`` (all 15 taut sets, unbounded
tensions), as ``intervalcdpr dgp carricato2012-4cable`` runs it. Each backend runs the same chunk tree
(the DGP's: ``DgpSettings.initial_chunks`` chunks per taut set; a chunk processes 8192 boxes and
hands the rest of its frontier back, split into 4 new chunks), so the equilibria, the undecided
boxes and the box counts of every set must be the same; the script checks it (the result's JSON
without its times) and asserts it after writing the JSON.

Backends, interleaved in each round: ``serial``; ``loky`` (``--n-jobs`` workers); ``dask`` on a
``LocalCluster(n_workers=--n-jobs, threads_per_worker=1)`` started here, or, with ``--scheduler
ADDR``, on the workers of a running cluster (e.g. ``dask scheduler`` and ``dask worker`` processes
started from the command line, see docs/parallel.md).

Run::

    python benchmarks/bench_parallel_dgp.py                         # writes benchmarks/results/parallel-dgp.json
    python benchmarks/bench_parallel_dgp.py --taut "1,2,3,4" --rounds 1
    python benchmarks/bench_parallel_dgp.py --backends serial dask --dask-workers 4 --out /tmp/dgp4.json
    python benchmarks/bench_parallel_dgp.py --backends serial dask --scheduler tcp://127.0.0.1:8786
    python benchmarks/bench_parallel_dgp.py --robot berti2012-ex1 --backends serial dask --dask-workers 4 \
        --rounds 2 --out benchmarks/results/parallel-dgp-localcluster4-steal.json

Each new worker pool (loky's in the first round, every LocalCluster) is warmed first, untimed: every
worker imports the package and searches a small taut set (``warm_worker``); the warm-up's wall and
CPU are recorded (``pool_warmup``). ``--cold`` times fresh pools as they come: a fresh worker pays
its imports (sympy, numba's kernel cache) inside the run: Berti's 7 sets on 4 fresh workers took
2.9-3.4 s of CPU per worker, against 1.4-2.1 s warmed (results/parallel-dgp-localcluster4-steal*.json).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from intervalcdpr.blas import limit_threads_before_numpy  # noqa: E402

# one BLAS thread in this process (its serial runs), as the command line and the workers have: an
# unpinned OpenBLAS doubled the serial run's CPU here (87.3 s against the loky workers' 40.8 s for
# the same 343 238 boxes) and took the second core from the other processes
limit_threads_before_numpy()
from _env import environment, git_commit, speed_probe  # noqa: E402

from intervalcdpr.robot import load_robot  # noqa: E402
from solvers.job import DgpJob  # noqa: E402


def comparable(res) -> dict:
    """The result's JSON without what depends on the clock (times)."""
    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if not k.startswith("time")}
        if isinstance(x, list):
            return [strip(v) for v in x]
        return x
    return strip(json.loads(json.dumps(res.to_dict(), default=float)))


def children_cpu() -> dict[int, float]:
    """CPU seconds (user + sys) of each living child process of this one (loky's workers, a
    LocalCluster's nannies and workers), by pid, read from the system (psutil, a dependency of
    distributed)."""
    import psutil

    out = {}
    for p in psutil.Process().children(recursive=True):
        try:
            t = p.cpu_times()
            out[p.pid] = t.user + t.system
        except psutil.Error:
            pass
    return out


def timed(job: DgpJob, **backend) -> dict:
    c0, w0, k0 = time.process_time(), time.perf_counter(), children_cpu()
    res = job.run(**backend)
    wall = time.perf_counter() - w0
    cpu_main = time.process_time() - c0
    # the workers' CPU during the run (loky's and a LocalCluster's workers are children of this
    # process; a cluster started elsewhere is not counted), per process (> 0.5 s: the busy ones)
    k1 = children_cpu()
    per = sorted((v - k0.get(pid, 0.0) for pid, v in k1.items()), reverse=True)
    busy = [c for c in per if c > 0.5]
    # An estimate, not a measurement: the wall time had the run's processes had the cores to
    # themselves, taken as the CPU of its busiest process (the main one serially; a worker otherwise).
    # It leaves out the time a worker waited for work, so it is a lower bound of that wall time.
    dedicated = max([cpu_main] + busy)
    return {"result": res, "wall_s": wall, "cpu_main_s": cpu_main,
            "cpu_workers_s": sum(per), "cpu_per_worker_s": busy, "dedicated_wall_estimate_s": dedicated,
            "boxes": res.stats["boxes"], "equilibria": len(res.equilibria), "complete": res.complete,
            "sets": [{"taut": [i + 1 for i in s.taut], "boxes": s.boxes, "time_s": s.time} for s in res.subsets]}


def warm_worker() -> float:
    """In a worker process: import the package and search a small taut set (Berti's {2, 3}, 578
    boxes), so that the imports (sympy, numba's cached HC4 kernel) are paid before the timed run;
    the CPU seconds it took."""
    c0 = time.process_time()
    from intervalcdpr.robot import load_robot
    from solvers.dgp import solve_dgp

    solve_dgp(load_robot("berti2012-ex1"), taut=[[1, 2]])
    return time.process_time() - c0


def warm_pool(backend: str, n_jobs: int, client=None) -> dict:
    """Run :func:`warm_worker` on every Dask worker (``client.run``), or ``n_jobs`` times on the
    loky pool (each idle worker takes one, so in practice every worker); untimed for the benchmark,
    recorded: the workers' start-up cost of a fresh pool (what a one-off run pays on top)."""
    t0 = time.perf_counter()
    if backend == "dask":
        cpu = list(client.run(warm_worker).values())
    else:
        from intervalcdpr.parallel import executor

        with executor("loky", n_jobs) as pool:
            futs = [pool.submit(warm_worker) for _ in range(n_jobs)]
            cpu = [f.result() for f in futs]
    return {"wall_s": time.perf_counter() - t0, "cpu_per_worker_s": cpu}


def write(args, env, probe, runs, dask_desc, rounds_done: int) -> bool:
    """Summarise the rounds run so far and write the JSON (after every round: a long run stopped
    early keeps its finished rounds); whether every backend gave the serial result."""
    best = {be: min(rs, key=lambda r: r["wall_s"]) for be, rs in runs.items()}
    t_ser = best["serial"]["wall_s"]
    summary = {f"serial_over_{be}": t_ser / r["wall_s"] for be, r in best.items() if be != "serial"}
    # per round, each backend against the serial run of the same round (interleaved)
    summary["per_round"] = [{be: runs["serial"][k]["wall_s"] / runs[be][k]["wall_s"] for be in runs if be != "serial"}
                            for k in range(rounds_done)]
    # the estimate with the cores to themselves (see timed): per round, serial over each backend
    summary["per_round_estimate_with_dedicated_cores"] = [
        {be: runs["serial"][k]["dedicated_wall_estimate_s"] / runs[be][k]["dedicated_wall_estimate_s"]
         for be in runs if be != "serial"} for k in range(rounds_done)]
    identical = all(r["identical_to_serial"] for rs in runs.values() for r in rs)
    print(json.dumps(summary, indent=1))
    out = {"benchmark": "parallel DGP: solve_dgp serial vs loky vs dask", "robot": args.robot, "taut": args.taut,
           "settings": {"n_jobs": args.n_jobs, "dask": dask_desc, "rounds": rounds_done},
           "environment": env, "speed_probe_ms": probe, "git_commit_at_end": git_commit(),
           "loadavg_at_end": list(os.getloadavg()), "runs": runs, "summary": summary, "all_identical": identical}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1, default=float))
    print(f"wrote {args.out}; results identical on every backend: {identical}", file=sys.stderr)
    return identical


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robot", default="carricato2012-4cable")
    ap.add_argument("--taut", default="all")
    ap.add_argument("--n-jobs", type=int, default=2, help="loky workers, and LocalCluster workers (default 2)")
    ap.add_argument("--dask-workers", type=int, help="LocalCluster worker processes (default: --n-jobs)")
    ap.add_argument("--scheduler", help="use the Dask cluster at this address instead of a LocalCluster")
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--backends", nargs="+", default=["serial", "loky", "dask"], choices=["serial", "loky", "dask"])
    ap.add_argument("--out", type=Path, default=HERE / "results" / "parallel-dgp.json")
    ap.add_argument("--cold", action="store_true",
                    help="time fresh worker pools as they are (default: warm each new pool first, untimed)")
    args = ap.parse_args(argv)
    if "serial" not in args.backends:
        ap.error("the serial backend is the reference: keep it in --backends")
    env = environment(("joblib", "distributed", "dask"))
    probe = [speed_probe()]
    job = DgpJob.from_options(load_robot(args.robot), {"taut": args.taut})
    # untimed: one box per taut set, so that every backend's run finds the compiled Jacobians in the
    # disk cache (intervalcdpr.cache); otherwise the first run alone would pay for them
    job.run(backend="serial", max_boxes=1)
    runs: dict[str, list] = {b: [] for b in args.backends}
    cluster = client = None
    ref = None
    dask_desc = None
    try:
        for rnd in range(args.rounds):
            for be in args.backends:
                print(f"round {rnd + 1}: {be} ...", file=sys.stderr, flush=True)
                if be == "serial":
                    r = timed(job, backend="serial")
                elif be == "loky":
                    warm = None if args.cold or rnd else warm_pool("loky", args.n_jobs)
                    r = timed(job, backend="loky", n_jobs=args.n_jobs)
                    r["pool_warmup"] = warm
                else:
                    warm = None
                    if client is None:
                        from distributed import Client, LocalCluster

                        if args.scheduler:
                            client = Client(args.scheduler, timeout="20s")
                            dask_desc = f"cluster at {args.scheduler}"
                        else:
                            n = args.dask_workers or args.n_jobs
                            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                   dashboard_address=None)
                            client = Client(cluster)
                            dask_desc = f"LocalCluster(n_workers={n}, threads_per_worker=1, processes=True)"
                        # every worker, before the first timed run (a LocalCluster starts them one by one)
                        client.wait_for_workers(args.dask_workers or args.n_jobs if not args.scheduler else 1)
                        warm = None if args.cold else warm_pool("dask", 0, client)
                    r = timed(job, backend="dask", client=client)
                    r["pool_warmup"] = warm
                    r["dask_workers"] = len(client.nthreads())
                    if cluster is not None:
                        # the LocalCluster lives for its run only: left idle through the next rounds'
                        # serial and loky runs, its workers (about 9 s of CPU each in a 430 s run) and
                        # its scheduler (in this process) took CPU from them
                        client.close()
                        cluster.close()
                        client = cluster = None
                res = r.pop("result")
                mine = comparable(res)
                if ref is None:
                    ref = mine
                r["identical_to_serial"] = mine == ref
                r["round"] = rnd + 1
                runs[be].append(r)
                print(f"  {be}: {r['wall_s']:.2f} s wall, {r['cpu_main_s']:.2f} s CPU in this process, "
                      f"{r['cpu_workers_s']:.2f} s in its child processes {r['cpu_per_worker_s']}, "
                      f"{r['boxes']} boxes, {r['equilibria']} equilibria, identical: {r['identical_to_serial']}",
                      file=sys.stderr, flush=True)
            write(args, env, probe + [speed_probe()], runs, dask_desc, rnd + 1)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    identical = write(args, env, probe + [speed_probe()], runs, dask_desc, args.rounds)
    assert identical, "backends disagree"
    return 0


if __name__ == "__main__":
    sys.exit(main())
