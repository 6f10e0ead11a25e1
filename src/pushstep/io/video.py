"""Offscreen rendering of a MuJoCo model to MP4 (mujoco.Renderer + imageio-ffmpeg)."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

import imageio.v2 as imageio  # noqa: E402
import mujoco  # noqa: E402

from pushstep.io.atomic import atomic_write  # noqa: E402


class FrameRecorder:
    """Renders frames of ``model``/``data`` from a tracking camera; ``save`` writes them as one MP4."""

    def __init__(self, model: mujoco.MjModel, width: int = 480, height: int = 360,
                 distance: float = 4.0, azimuth: float = 120.0, elevation: float = -15.0,
                 lookat: Iterable[float] | None = None):
        self.model = model
        self.renderer = mujoco.Renderer(model, height=height, width=width)
        self.camera = mujoco.MjvCamera()
        self.camera.distance = distance
        self.camera.azimuth = azimuth
        self.camera.elevation = elevation
        self.fixed_lookat = None if lookat is None else np.asarray(lookat, dtype=float)
        self.frames: list[np.ndarray] = []

    def capture(self, data: mujoco.MjData, lookat: np.ndarray | None = None) -> None:
        target = self.fixed_lookat if lookat is None else lookat
        if target is None:
            target = data.subtree_com[0]
        self.camera.lookat[:] = target
        self.renderer.update_scene(data, camera=self.camera)
        self.frames.append(self.renderer.render().copy())

    def save(self, path: str | os.PathLike, fps: float) -> Path:
        if not self.frames:
            raise ValueError("video: no frames were captured")

        def write(tmp: str) -> None:
            with imageio.get_writer(tmp, fps=fps, codec="libx264", format="FFMPEG",
                                    macro_block_size=8, quality=7) as writer:
                for frame in self.frames:
                    writer.append_data(frame)

        return atomic_write(path, write, suffix=".mp4")

    def close(self) -> None:
        self.renderer.close()
