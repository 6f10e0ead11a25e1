"""Atomic training checkpoints (write a temporary file, then ``os.replace``) with every RNG state."""
from __future__ import annotations

import os
import random
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pushstep.io.atomic import atomic_write

CHECKPOINT_NAME = "checkpoint.pt"


def rng_states() -> dict[str, Any]:
    """The global RNG states of Python, numpy and torch."""
    return {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state()}


def set_rng_states(states: dict[str, Any]) -> None:
    random.setstate(states["python"])
    np.random.set_state(states["numpy"])
    torch.set_rng_state(states["torch"])


def save_checkpoint(path: str | os.PathLike, payload: dict[str, Any]) -> Path:
    """``torch.save`` ``payload`` (with the current RNG states added) atomically to ``path``."""
    payload = {**payload, "rng": rng_states()}
    return atomic_write(path, lambda tmp: torch.save(payload, tmp), suffix=".pt")


def load_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    """Load a checkpoint written by :func:`save_checkpoint` (on the CPU)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"checkpoint: {path} does not exist")
    return torch.load(path, map_location="cpu", weights_only=False)


class CheckpointClock:
    """The loop side of a run's checkpoints: ``tick()`` after every iteration saves (``save()``) once
    ``minutes`` have passed since the last save, and says whether a test's ``stop_after`` iterations are done
    (the process then ends as if killed right after a checkpoint)."""

    def __init__(self, minutes: float, save, stop_after: int | None = None):
        self.minutes, self.save, self.stop_after = minutes, save, stop_after
        self.last, self.ran = time.monotonic(), 0

    def tick(self) -> bool:
        self.ran += 1
        if time.monotonic() - self.last >= 60.0 * self.minutes:
            self.save()
            self.last = time.monotonic()
        return self.stop_after is not None and self.ran >= self.stop_after
