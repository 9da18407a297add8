#!/usr/bin/env python
"""A Dask cluster started from the command line (loopback only), used by ``intervalcdpr dgp``.

Starts ``dask scheduler --host 127.0.0.1`` and ``--workers`` ``dask worker`` processes (one thread
each) on this machine, runs the same ``intervalcdpr dgp`` command serially and with
``--backend dask --scheduler tcp://127.0.0.1:PORT``, and checks that the two JSON outputs are the
same once their times are taken out. The processes it started are stopped at the end (by their
pid). The record goes to ``benchmarks/results/parallel-dask-cli.json``.

This is the command sequence of docs/parallel.md, scripted::

    dask scheduler --host 127.0.0.1 --port 8786 --no-dashboard &
    dask worker tcp://127.0.0.1:8786 --nthreads 1 --no-dashboard &      # as many as wanted
    intervalcdpr dgp berti2012-ex1 --backend dask --scheduler tcp://127.0.0.1:8786 --json dask.json
    intervalcdpr dgp berti2012-ex1 --json serial.json

Run::

    python benchmarks/bench_dask_cli.py                        # berti2012-ex1, 2 workers
    python benchmarks/bench_dask_cli.py --workers 4 --robot carricato2012-4cable
    python benchmarks/bench_dask_cli.py --rounds 2 --out benchmarks/results/parallel-dask-cli-steal.json

Besides the wall times it records the command's own CPU, each worker's CPU during the Dask run and
the estimate with the cores to themselves (serial CPU / the busiest process's CPU), because the
machine is often shared.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _env import environment, git_commit  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def without_times(x):
    if isinstance(x, dict):
        return {k: without_times(v) for k, v in x.items() if not k.startswith("time")}
    if isinstance(x, list):
        return [without_times(v) for v in x]
    return x


#: the environment of the processes started here: this checkout's code first on their path, so that
#: the scheduler, the workers and the command run it, not another installed copy of the package
CHILD_ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (str(HERE.parent), os.environ.get("PYTHONPATH"))
                                                         if p)}


def process_cpu(procs: list[subprocess.Popen]) -> list[float]:
    """CPU seconds (user + sys) of each of the processes (the workers) so far, read from the system
    (psutil, a dependency of distributed), with their children (a worker's nanny runs it in one)."""
    import psutil

    out = []
    for p in procs:
        try:
            pp = psutil.Process(p.pid)
            total = 0.0
            for q in [pp, *pp.children(recursive=True)]:
                t = q.cpu_times()
                total += t.user + t.system
            out.append(total)
        except psutil.Error:
            out.append(float("nan"))
    return out


def run_cli(argv: list[str], workers: list[subprocess.Popen] | None = None) -> dict:
    """Run the command; its wall time, its own CPU (user + sys of the process, waited for) and the
    CPU each of ``workers`` spent meanwhile."""
    import resource

    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    k0 = process_cpu(workers or [])
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "intervalcdpr.cli", *argv], capture_output=True, text=True,
                          env=CHILD_ENV)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    per = [b - a for a, b in zip(k0, process_cpu(workers or []))]
    if proc.returncode != 0:
        raise SystemExit(f"intervalcdpr {' '.join(argv)} failed: {proc.stderr.strip()[-400:]}")
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    # with the cores to themselves, the run would take at least its busiest process's CPU (an
    # estimate that leaves out the time a worker waited for work; see bench_parallel_dgp.py)
    return {"argv": ["intervalcdpr", *argv], "wall_s": wall, "cpu_command_s": cpu, "cpu_per_worker_s": per,
            "dedicated_wall_estimate_s": max([cpu] + per)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robot", default="berti2012-ex1")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=1, help="dask then serial, interleaved (default 1)")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "parallel-dask-cli.json")
    args = ap.parse_args(argv)
    dask_cmd = shutil.which("dask")
    if dask_cmd is None:
        raise SystemExit("the dask command is not installed (pip install '.[dask]')")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    tmp = Path(tempfile.mkdtemp(prefix="intervalcdpr-dask-cli-"))
    started: list[subprocess.Popen] = []
    logs = []
    env = environment(("distributed", "dask"))
    try:
        log = open(tmp / "scheduler.log", "w")
        logs.append(log)
        started.append(subprocess.Popen([dask_cmd, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                         "--no-dashboard"], stdout=log, stderr=subprocess.STDOUT, env=CHILD_ENV))
        for k in range(args.workers):
            log = open(tmp / f"worker{k}.log", "w")
            logs.append(log)
            started.append(subprocess.Popen([dask_cmd, "worker", address, "--nthreads", "1", "--no-dashboard",
                                             "--host", "127.0.0.1"], stdout=log, stderr=subprocess.STDOUT,
                                            env=CHILD_ENV))
        from distributed import Client

        with Client(address, timeout="60s") as c:        # wait until every worker has joined
            c.wait_for_workers(args.workers, timeout=120)
            workers = len(c.nthreads())
        base = [args.robot, "--quiet"]
        runs: dict[str, list] = {"dask": [], "serial": []}
        same = True
        for _ in range(args.rounds):
            runs["dask"].append(run_cli(["dgp", *base, "--backend", "dask", "--scheduler", address, "--json",
                                         str(tmp / "dask.json")], started[1:]))
            runs["serial"].append(run_cli(["dgp", *base, "--json", str(tmp / "serial.json")]))
            a = json.loads((tmp / "dask.json").read_text())
            b = json.loads((tmp / "serial.json").read_text())
            same = same and without_times(a) == without_times(b)
    finally:
        for p in reversed(started):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in reversed(started):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
        for log in logs:
            log.close()
    out = {"benchmark": "dask scheduler + dask worker from the command line (loopback), intervalcdpr dgp",
           "robot": args.robot, "scheduler": "dask scheduler --host 127.0.0.1 --no-dashboard",
           "worker": "dask worker ADDR --nthreads 1 --no-dashboard --host 127.0.0.1", "workers": workers,
           "environment": env, "git_commit_at_end": git_commit(), "loadavg_at_end": list(os.getloadavg()),
           "runs": runs,
           "summary": {"serial_over_dask_wall": [s["wall_s"] / d["wall_s"]
                                                 for s, d in zip(runs["serial"], runs["dask"])],
                       "serial_over_dask_estimate_with_dedicated_cores": [
                           s["dedicated_wall_estimate_s"] / d["dedicated_wall_estimate_s"]
                           for s, d in zip(runs["serial"], runs["dask"])]},
           "equilibria": len(b["equilibria"]), "boxes": b["stats"]["boxes"], "complete": b["complete"],
           "same_json_without_times": same}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1))
    print(json.dumps({k: out[k] for k in ("workers", "runs", "summary", "equilibria", "boxes", "complete",
                                          "same_json_without_times")}, indent=1))
    shutil.rmtree(tmp, ignore_errors=True)
    assert same, "the Dask run's JSON differs from the serial one"
    return 0


if __name__ == "__main__":
    sys.exit(main())
