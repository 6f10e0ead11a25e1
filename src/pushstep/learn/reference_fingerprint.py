"""Whether a checkpoint's reference windows are the ones a resumed run loads.

The windows are computed from the clips at every start; numpy's and MuJoCo's vectorised kernels round
differently on different CPUs (AVX-512 against AVX2), so a bitwise digest of them changes with the machine
although no motion changed. The fingerprint is a few statistics of the windows, compared with a tolerance
far above rounding and far below what a changed clip or feature moves."""
from __future__ import annotations

import hashlib
from typing import Any

import numpy as np

FINGERPRINT_RTOL = 1e-5
"""Relative tolerance of the comparison: float32 rounding moves the statistics by ~1e-7."""


def reference_fingerprint(windows: np.ndarray) -> np.ndarray:
    """(2 + 3 F,) float64: the window count and frame count, then per feature the mean, the mean absolute
    value and the root mean square over all windows and frames of ``windows`` (M, frames, F)."""
    if windows.ndim != 3 or windows.size == 0:
        raise ValueError(f"windows: expected a non-empty (M, frames, F) array, got shape {windows.shape}")
    flat = windows.reshape(-1, windows.shape[-1]).astype(np.float64)
    return np.concatenate([[windows.shape[0], windows.shape[1]], flat.mean(axis=0), np.abs(flat).mean(axis=0),
                           np.sqrt(np.mean(flat ** 2, axis=0))])


def bitwise_digest(windows: np.ndarray) -> str:
    """SHA-1 of the windows' bytes (what checkpoints before the fingerprint stored)."""
    return hashlib.sha1(np.ascontiguousarray(windows).tobytes()).hexdigest()


def reference_change_note(state: dict[str, Any], windows: np.ndarray, source: str) -> str | None:
    """A note for a resume whose reference windows differ from the checkpoint's ``state``; None if they match."""
    saved = state.get("reference_fingerprint")
    if saved is not None:
        now = reference_fingerprint(windows)
        saved = np.asarray(saved, dtype=np.float64)
        if saved.shape == now.shape and np.allclose(now, saved, rtol=FINGERPRINT_RTOL, atol=1e-9):
            return None
        return (f"note: the reference motions changed since the checkpoint (now {source}); "
                "the discriminator continues on the new ones")
    digest = state.get("reference_digest")
    if digest is None or digest == bitwise_digest(windows):
        return None
    return (f"note: the reference windows ({source}) differ bitwise from the checkpoint's: the motions changed, "
            "or this CPU rounds their features differently (the checkpoint predates the fingerprint that tells "
            "the two apart); the discriminator continues on these")
