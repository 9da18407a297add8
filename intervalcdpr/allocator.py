"""The C allocator of a search process: freed numpy temporaries kept on the heap (glibc).

A search allocates and frees numpy temporaries of 0.1 to 30 MB in every batch. With glibc's
defaults these are served by ``mmap`` once the dynamic threshold is off, and the heap's free top
is given back to the system above 128 KiB, so the next batch's arrays are page-faulted in and
zeroed by the kernel again. Measured on ``intervalcdpr dgp carricato2012-4cable`` (15 taut sets,
quiet machine, one process): 19.4 s user + 9.2 s system CPU with the defaults, 19.3 s + 0.29 s with
the thresholds below (arrays below 32 MiB on the heap, memory returned to the system above 64 MiB
of free heap); Dask's nanny sets ``MALLOC_TRIM_THRESHOLD_=65536``, which turns the dynamic
threshold off in its workers (the paving of ``benchmarks/bench_parallel.py``: 2.2 s of system CPU
in 9.6 s of chunk CPU, 0.09 s with these thresholds). Nothing changes what is computed.
"""
from __future__ import annotations

import functools
import sys

__all__ = ["keep_freed_memory"]

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3      #: glibc's mallopt parameters (malloc.h)
#: arrays below this size come from the heap (glibc's largest mmap threshold on 64-bit systems)
MMAP_THRESHOLD = 32 << 20
#: free memory at the top of the heap kept for the next batch, up to this size
TRIM_THRESHOLD = 64 << 20


@functools.cache
def keep_freed_memory() -> bool:
    """Set glibc's mmap and trim thresholds (module docstring) in this process, once; whether it
    was done (False off Linux or without glibc). Called by the command line and by each worker
    process before its first chunk."""
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    try:
        libc = ctypes.CDLL("libc.so.6")
        return bool(libc.mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(
            libc.mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
    except (OSError, AttributeError):        # not glibc
        return False
