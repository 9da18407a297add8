"""intervalcdpr.allocator: freed numpy temporaries stay on the heap (page faults counted)."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

_LOOP = """
import resource, sys
import numpy as np
if sys.argv[1] == "keep":
    from intervalcdpr.allocator import keep_freed_memory
    assert keep_freed_memory()
x = np.ones(1 << 20)                       # 8 MB, as a batch's temporaries
start = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(50):
    x = x + 1.0                           # a new 8 MB array each time, the old one freed
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - start)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_temporaries_are_not_mapped_again_in_a_process_like_a_dask_worker():
    # Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536, which maps every 8 MB temporary afresh (about 500
    # page faults each, with the kernel's fault-around); with keep_freed_memory the heap keeps them
    env = dict(os.environ, MALLOC_TRIM_THRESHOLD_="65536")

    def faults(mode):
        out = subprocess.run([sys.executable, "-c", _LOOP, mode], env=env, capture_output=True, text=True, check=True)
        return int(out.stdout.strip())
    mapped, kept = faults("default"), faults("keep")
    assert mapped > 10_000 and kept * 10 < mapped          # measured: 25 801 against 516
