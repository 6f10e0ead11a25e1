import subprocess
import sys

import pytest

from pushstep.learn.allocator import retain_freed_memory

# Allocates and frees arrays of 80 KB-8 MB as a training loop does; prints the minor page faults it caused.
_WORKLOAD = """
import resource, sys
import numpy as np
from pushstep.learn.allocator import retain_freed_memory
if sys.argv[1] == "tuned":
    assert retain_freed_memory()
rng = np.random.default_rng(0)
def churn(rounds):
    for _ in range(rounds):
        arrays = [np.ones(int(size)) for size in rng.integers(10_000, 1_000_000, 8)]
        del arrays
churn(3)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
churn(50)
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _faults(mode: str) -> int:
    out = subprocess.run([sys.executable, "-c", _WORKLOAD, mode], capture_output=True, text=True, check=True)
    return int(out.stdout.strip())


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc malloc tuning")
def test_retained_memory_removes_the_page_faults_of_reallocating_big_buffers():
    assert retain_freed_memory()
    default, tuned = _faults("default"), _faults("tuned")
    assert default > 10_000  # the workload does fault under glibc's defaults
    assert tuned < 0.1 * default
