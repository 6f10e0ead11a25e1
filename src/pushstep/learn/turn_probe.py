"""Does a run's discriminator see turning? It scores the reference clips turned at constant yaw rates.

The clips never turn; a policy that turns while it recovers is told apart from them only if the
discriminator's windows (5 frames, relative to the latest root) carry the yaw rate. Each clip is rotated
about the vertical through its first root position by ``rate * t``: a rigid motion of every frame, so only
the turning differs from the clip the discriminator was trained on.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import torch

from pushstep.learn.discriminator import Discriminator
from pushstep.learn.features import reference_windows
from pushstep.learn.envs import DISC_FRAMES
from pushstep.learn.train_config import config_from_dict

DEFAULT_RATES_DEG_S = (0.0, 15.0, 30.0, 60.0, 90.0)


def turn_clip(qpos: np.ndarray, fps: float, rate_deg_s: float) -> np.ndarray:
    """(T, 7 + J) configurations turned about the vertical through the first root position by
    ``rate_deg_s * t`` (the heading changes at that rate; joint angles are unchanged)."""
    if not math.isfinite(rate_deg_s):
        raise ValueError(f"rate_deg_s must be finite, got {rate_deg_s}")
    q = np.array(qpos, dtype=float)
    angle = np.radians(rate_deg_s) * np.arange(len(q)) / fps
    cos, sin = np.cos(angle), np.sin(angle)
    rel = q[:, :2] - q[0, :2]
    q[:, 0] = q[0, 0] + cos * rel[:, 0] - sin * rel[:, 1]
    q[:, 1] = q[0, 1] + sin * rel[:, 0] + cos * rel[:, 1]
    # Root quaternion (w, x, y, z) premultiplied by the yaw quaternion (cos a/2, 0, 0, sin a/2).
    w, z = np.cos(angle / 2), np.sin(angle / 2)
    qw, qx, qy, qz = q[:, 3].copy(), q[:, 4].copy(), q[:, 5].copy(), q[:, 6].copy()
    q[:, 3], q[:, 4] = w * qw - z * qz, w * qx - z * qy
    q[:, 5], q[:, 6] = w * qy + z * qx, w * qz + z * qw
    return q


def load_discriminator(checkpoint: str | os.PathLike) -> tuple[Discriminator, float]:
    """The discriminator of a training checkpoint and the run's control rate (Hz)."""
    import tomllib

    path = Path(checkpoint)
    if not path.is_file():
        raise ValueError(f"checkpoint: {path} does not exist")
    state = torch.load(path, map_location="cpu", weights_only=False)
    if not isinstance(state, dict) or "disc" not in state or "config_toml" not in state:
        raise ValueError(f"checkpoint: {path} is not a training checkpoint (no discriminator)")
    config = config_from_dict(tomllib.loads(state["config_toml"]))
    frame_dim = state["disc"]["input_norm.mean"].numel() // DISC_FRAMES
    disc = Discriminator(frame_dim, DISC_FRAMES, config.disc)
    disc.load_state_dict(state["disc"])
    disc.eval()
    return disc, config.env.control_hz


def turning_scores(checkpoint: str | os.PathLike, motions_dir: str | os.PathLike | None = None,
                   rates_deg_s=DEFAULT_RATES_DEG_S) -> dict:
    """Per yaw rate: the mean imitation reward of the turned clips' windows, and the shares at -1 and above 0."""
    from pushstep.motion.synth import load_dataset

    rates = [float(r) for r in rates_deg_s]
    if not rates or not all(math.isfinite(r) for r in rates):
        raise ValueError(f"yaw_rates: finite numbers needed, got {list(rates_deg_s)}")
    disc, control_hz = load_discriminator(checkpoint)
    clips = load_dataset(motions_dir)
    fps = [c.fps for c in clips]
    rows = []
    for rate in rates:
        windows = reference_windows([turn_clip(c.qpos, c.fps, rate) for c in clips], fps, control_hz, DISC_FRAMES)
        reward = disc.reward(torch.as_tensor(windows)).numpy()
        rows.append({"yaw_rate_deg_s": float(rate), "r_imit_mean": float(reward.mean()),
                     "share_at_minus_1": float(np.mean(reward <= -0.99)), "share_above_0": float(np.mean(reward > 0.0))})
    return {"checkpoint": str(checkpoint), "clips": len(clips), "windows_per_rate": int(len(windows)), "rates": rows}
