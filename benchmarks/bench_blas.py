#!/usr/bin/env python
"""CPU (user + sys) against wall time of one command, BLAS threads as the command line sets them
against OpenBLAS unpinned (as many threads as cores, what the command did before it limited them).

Each round runs the command once per mode, interleaved (the machine is shared: compare within a
round); the CPU is the child's ``wait4`` rusage, the whole process. Modes:

* ``default``: the environment without any of ``intervalcdpr.blas.BLAS_THREAD_VARIABLES``, so the
  command line sets one thread itself;
* ``unpinned``: ``OPENBLAS_NUM_THREADS`` (and OpenMP's, MKL's) = the number of cores, OpenBLAS's own
  default.

Run::

    python benchmarks/bench_blas.py                     # writes benchmarks/results/blas.json
    python benchmarks/bench_blas.py --rounds 1 -- dgp berti2012-ex1 --taut 1,2
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _env import environment, git_commit, speed_probe  # noqa: E402

from intervalcdpr.blas import BLAS_THREAD_VARIABLES  # noqa: E402

DEFAULT_COMMAND = ["dgp", "berti2012-ex1", "--taut", "1,2,3", "--quiet"]


def run_once(argv: list[str], env: dict) -> dict:
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "intervalcdpr.cli", *argv], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, ru = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"command failed ({proc.returncode}): {err.strip()[-400:]}")
    return {"wall_s": wall, "user_s": ru.ru_utime, "sys_s": ru.ru_stime, "cpu_s": ru.ru_utime + ru.ru_stime,
            "cpu_over_wall": (ru.ru_utime + ru.ru_stime) / wall}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", type=Path, default=HERE / "results" / "blas.json")
    ap.add_argument("command", nargs="*", help="the intervalcdpr command (default: %(default)s)")
    args = ap.parse_args(argv)
    command = args.command or DEFAULT_COMMAND
    base = {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_VARIABLES}
    cores = str(os.cpu_count() or 1)
    modes = {"default": base, "unpinned": {**base, **{k: cores for k in BLAS_THREAD_VARIABLES}}}
    env = environment()
    probe0 = speed_probe()
    runs: dict[str, list] = {m: [] for m in modes}
    for r in range(args.rounds):
        for m, e in modes.items():
            res = run_once(command, e)
            runs[m].append(res)
            print(f"round {r + 1}: {m:9s} wall {res['wall_s']:6.2f} s  user {res['user_s']:6.2f} s  "
                  f"sys {res['sys_s']:5.2f} s  CPU/wall {res['cpu_over_wall']:.2f}", file=sys.stderr, flush=True)
    ratio = [a["cpu_s"] / b["cpu_s"] for a, b in zip(runs["unpinned"], runs["default"])]
    wall_ratio = [a["wall_s"] / b["wall_s"] for a, b in zip(runs["unpinned"], runs["default"])]
    summary = {"cpu_unpinned_over_default_per_round": ratio, "wall_unpinned_over_default_per_round": wall_ratio,
               "best_cpu_s": {m: min(x["cpu_s"] for x in v) for m, v in runs.items()},
               "best_wall_s": {m: min(x["wall_s"] for x in v) for m, v in runs.items()}}
    print(json.dumps(summary, indent=1))
    out = {"benchmark": "BLAS threads: the command line's default (one thread) against OpenBLAS unpinned",
           "command": ["intervalcdpr", *command], "modes": {"default": "no BLAS variable set",
                                                             "unpinned": f"BLAS variables = {cores}"},
           "environment": env, "speed_probe_ms": [probe0, speed_probe()], "git_commit_at_end": git_commit(),
           "loadavg_at_end": list(os.getloadavg()), "runs": runs, "summary": summary}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
