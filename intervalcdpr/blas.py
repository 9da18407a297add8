"""How many threads the BLAS library of a process may use: one, unless the environment says otherwise.

The searches multiply small matrices (12 x 12 per box, batched), where a
second OpenBLAS thread nearly doubles the CPU for no shorter wall time
(``intervalcdpr dgp berti2012-ex1 --taut 1,2,3``, 3 interleaved rounds:
12.6-14.7 s of CPU unpinned against 7.3-9.7 s with one thread, and a longer
wall time in every round; ``benchmarks/bench_blas.py``, docs/performance.md) and fights the
other workers of a parallel run for the cores. BLAS libraries read these
variables once, when they are loaded: they are set before numpy is imported
(the command line) or in the environment a worker process starts with
(loky's workers; Dask's nanny sets the same ones by default).

No numpy here: the command line imports this module before anything loads numpy.
"""
from __future__ import annotations

import os
import sys
from typing import Mapping

__all__ = ["BLAS_THREAD_VARIABLES", "single_threaded_environment", "limit_threads_before_numpy"]

#: the variables of OpenBLAS, OpenMP and MKL that set their number of threads
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def single_threaded_environment(environ: Mapping[str, str] | None = None) -> dict[str, str]:
    """Each variable of :data:`BLAS_THREAD_VARIABLES` as ``environ`` (default ``os.environ``) sets
    it, ``"1"`` where it does not: the environment a worker process is started with."""
    environ = os.environ if environ is None else environ
    return {k: environ.get(k, "1") for k in BLAS_THREAD_VARIABLES}


def limit_threads_before_numpy() -> bool:
    """Put :func:`single_threaded_environment` into ``os.environ`` (an explicit setting is kept) if
    numpy is not loaded yet, so that this process and its children start with one BLAS thread; a
    process that has loaded numpy (a notebook or a test calling the command line's ``main``) is left
    as it is. Whether it was done."""
    if "numpy" in sys.modules:
        return False
    os.environ.update(single_threaded_environment())
    return True
