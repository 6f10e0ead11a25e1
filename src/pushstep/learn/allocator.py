"""Keep freed memory in the process heap, so a training loop's big buffers are reused without page faults.

glibc serves blocks above its mmap threshold (128 KiB at first) with fresh mappings and hands freed heap tops
back to the kernel past its trim threshold. A PPO update allocates and frees tensors of 0.1-15 MB thousands of
times per batch, and with the defaults many of them touch fresh pages again: 1 000-40 000 minor page faults
per update of configs/pretrain.toml. Raising both thresholds keeps the memory mapped: 0-9 000 faults. With a
training run beside it the update took 0.73 s of CPU instead of 0.89 s; on an idle machine the difference
was within the noise (0.60-0.76 s against 0.62-0.76 s).
"""
from __future__ import annotations

import ctypes
import ctypes.util

MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024
"""Blocks below this come from the heap (glibc's upper limit for this setting on 64-bit systems)."""
TRIM_THRESHOLD_BYTES = 256 * 1024 * 1024
"""Free memory at the top of the heap is returned to the kernel only beyond this."""

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3


def retain_freed_memory() -> bool:
    """Set glibc's mmap and trim thresholds (process-wide; numerics are unchanged). Returns False where the C
    library is not glibc (nothing is changed there)."""
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)) and bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES))
