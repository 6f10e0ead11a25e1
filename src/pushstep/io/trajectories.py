"""Trajectory output that pedestrian-dynamics tools read: PedPy's text format.

Load with ``pedpy.load_trajectory_from_txt(trajectory_file=path)``: whitespace-separated columns
``id frame x y z`` in metres, with the frame rate and unit in ``#`` header lines.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from pushstep.io.atomic import atomic_write


class TrajectoryRecorder:
    """Collects one (N, 3) position array per frame (e.g. every agent's CoM at each control step)."""

    def __init__(self, fps: float, description: str = "centre of mass"):
        if not np.isfinite(fps) or fps <= 0:
            raise ValueError(f"fps must be positive, got {fps!r}")
        self.fps = float(fps)
        self.description = description
        self.frames: list[np.ndarray] = []

    def add(self, positions: np.ndarray) -> None:
        positions = np.asarray(positions, dtype=float)
        if positions.ndim != 2 or positions.shape[1] not in (2, 3):
            raise ValueError(f"positions must be (N, 2) or (N, 3), got {positions.shape}")
        if self.frames and positions.shape != self.frames[0].shape:
            raise ValueError("positions must keep the same number of agents in every frame")
        self.frames.append(positions)

    def array(self) -> np.ndarray:
        """(T, N, 3) positions (z = 0 where only planar positions were given)."""
        stacked = np.stack(self.frames)
        if stacked.shape[2] == 2:
            stacked = np.concatenate([stacked, np.zeros(stacked.shape[:2] + (1,))], axis=2)
        return stacked

    def write_pedpy(self, path: str | os.PathLike) -> Path:
        return write_pedpy_txt(path, self.array(), self.fps, self.description)


def write_pedpy_txt(path: str | os.PathLike, positions: np.ndarray, fps: float,
                    description: str = "centre of mass") -> Path:
    """Write (T, N, 3) ``positions`` as a PedPy trajectory text file (ids 1..N, frames 0..T-1)."""
    positions = np.asarray(positions, dtype=float)
    if positions.ndim != 3 or positions.shape[2] != 3:
        raise ValueError(f"positions must be (T, N, 3), got {positions.shape}")
    if not np.all(np.isfinite(positions)):
        raise ValueError("positions must be finite")
    frames, agents = positions.shape[:2]
    ids = np.repeat(np.arange(1, agents + 1), frames)
    frame = np.tile(np.arange(frames), agents)
    rows = positions.transpose(1, 0, 2).reshape(-1, 3)
    header = (f"# pushstep trajectories ({description})\n# framerate: {fps:g}\n# unit: in m\n"
              f"# id frame x/m y/m z/m\n")

    def write(tmp: str) -> None:
        with open(tmp, "w") as handle:
            handle.write(header)
            np.savetxt(handle, np.column_stack([ids, frame, rows]), fmt=["%d", "%d", "%.5f", "%.5f", "%.5f"])

    return atomic_write(path, write)
