#!/usr/bin/env python
"""Start-up and total time of one command, the Jacobian cache cold (empty folder) against warm.

Each round runs the command twice in a fresh cache folder (the first run is cold, the second warm)
and once more under ``python -X importtime`` (the imports, warm). Per run: wall, CPU (user + sys of
the child), the search time that the command reports (``stats.time_s`` of its JSON: solve_dgp, from
the robot to the result) and the rest of the wall time (start-up: interpreter, imports, robot file,
output). Interleaved rounds (the machine is shared).

Run::

    python benchmarks/bench_startup.py                           # writes benchmarks/results/startup.json
    python benchmarks/bench_startup.py --rounds 1 -- dgp berti2012-ex1 --taut 1,2,3
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _env import environment, git_commit, speed_probe  # noqa: E402

from intervalcdpr.cache import CACHE_ENV  # noqa: E402

DEFAULT_COMMAND = ["dgp", "berti2012-ex1", "--quiet"]


def run(argv: list[str], env: dict, importtime: bool = False) -> dict:
    t0 = time.perf_counter()
    pre = ["-X", "importtime"] if importtime else []
    proc = subprocess.Popen([sys.executable, *pre, "-m", "intervalcdpr.cli", *argv], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    err = proc.stderr.read().decode(errors="replace")
    _, status, ru = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"command failed: {err.strip()[-400:]}")
    out = {"wall_s": wall, "cpu_s": ru.ru_utime + ru.ru_stime}
    if importtime:
        # top-level imports (no leading spaces before the module name) add up to the import time
        tops = [int(m.group(1)) for m in re.finditer(r"^import time:\s+\d+ \|\s+(\d+) \| \S", err, re.M)]
        out["imports_s"] = sum(tops) / 1e6
        heavy = {}
        for m in re.finditer(r"^import time:\s+\d+ \|\s+(\d+) \|( *)(\S+)$", err, re.M):
            if m.group(3) in ("sympy", "numpy", "flint", "mpmath", "scipy", "matplotlib", "dask", "distributed"):
                heavy[m.group(3)] = max(heavy.get(m.group(3), 0), int(m.group(1)) / 1e6)
        out["heavy_imports_s"] = heavy
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--out", type=Path, default=HERE / "results" / "startup.json")
    ap.add_argument("command", nargs="*")
    args = ap.parse_args(argv)
    command = args.command or DEFAULT_COMMAND
    probe = [speed_probe()]
    env0 = environment()
    rounds = []
    for r in range(args.rounds):
        with tempfile.TemporaryDirectory(prefix="intervalcdpr-cache-") as folder:
            env = {**os.environ, CACHE_ENV: folder}
            res = {}
            for mode in ("cold", "warm"):
                jpath = Path(folder) / f"{mode}.json"
                res[mode] = run([*command, "--json", str(jpath)], env)
                res[mode]["search_s"] = json.loads(jpath.read_text())["stats"]["time_s"]
                res[mode]["startup_s"] = res[mode]["wall_s"] - res[mode]["search_s"]
            res["imports"] = run(command, env, importtime=True)
        rounds.append(res)
        print(f"round {r + 1}: " + "; ".join(
            f"{m} wall {v['wall_s']:.2f} s, CPU {v['cpu_s']:.2f} s, solve {v['search_s']:.2f} s"
            for m, v in res.items() if m != "imports")
              + f"; imports {res['imports']['imports_s']:.2f} s {res['imports']['heavy_imports_s']}",
              file=sys.stderr, flush=True)
    probe.append(speed_probe())
    out = {"benchmark": "start-up and total time, Jacobian cache cold vs warm", "command": ["intervalcdpr", *command],
           "environment": env0, "speed_probe_ms": probe, "git_commit_at_end": git_commit(),
           "loadavg_at_end": list(os.getloadavg()), "rounds": rounds}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
