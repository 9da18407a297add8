"""What every benchmark records about the run: date, versions, machine, load, git commit."""
from __future__ import annotations

import datetime as _dt
import os
import pathlib
import platform
import subprocess

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent


def git_commit() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=False).stdout.strip() or None
    except OSError:
        return None


def speed_probe(rounds: int = 5) -> float:
    """CPU milliseconds of a fixed numpy workload shaped like the solvers' (elementwise passes over
    arrays of 16 384 floats), the fastest of ``rounds``: this machine is a shared virtual one whose
    speed drifts by up to 2x within an hour, so benchmarks record it before and after their runs."""
    import time

    a = np.linspace(1.0, 2.0, 16384)
    b = a[::-1].copy()
    best = float("inf")
    for _ in range(rounds):
        t = time.process_time()
        for _ in range(400):
            c = np.where(a > b, a * b + a, a - b)
            np.minimum(c, b, out=c)
        best = min(best, time.process_time() - t)
    return 1e3 * best


def environment(modules=()) -> dict:
    """Facts of this run; ``modules`` adds the versions of those packages."""
    try:
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                                    capture_output=True, text=True, check=False).stdout.strip())
    except OSError:
        dirty = None
    versions = {"numpy": np.__version__}
    for mod in modules:
        try:
            versions[mod] = __import__(mod).__version__
        except ImportError:
            versions[mod] = None
    return {"date": _dt.datetime.now().isoformat(timespec="seconds"), "python": platform.python_version(),
            **versions, "machine": platform.machine(), "cpu_count": os.cpu_count(),
            "loadavg_at_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
            "git_commit": git_commit(), "git_dirty": dirty}
