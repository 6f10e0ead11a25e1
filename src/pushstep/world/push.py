"""Push schedules: a horizontal force on each agent's upper-back site over a time window.

The force is applied through ``xfrc_applied`` of the upper-trunk body as the force plus the torque
(site - body CoM) x force, i.e. exactly a point force at the push site.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PUSH_SITE = "push_back"
PUSH_BODY = "upper_trunk"
TIME_TOLERANCE_S = 1e-7


@dataclass(frozen=True)
class PushSchedule:
    """One push per agent (arrays of length N; a zero force means no push)."""

    angle_deg: np.ndarray
    """Horizontal push direction relative to the agent's heading, degrees (0 = pushed forward, from behind;
    90 = pushed towards the agent's left)."""
    force_N: np.ndarray
    """Force magnitude, newtons (>= 0)."""
    onset_s: np.ndarray
    """Start time of the push, seconds of simulation time."""
    duration_s: np.ndarray
    """How long the push lasts, seconds (>= 0)."""

    def __post_init__(self) -> None:
        arrays = {name: np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
                  for name in ("angle_deg", "force_N", "onset_s", "duration_s")}
        n = len(arrays["force_N"])
        for name, value in arrays.items():
            if value.ndim != 1 or len(value) != n:
                raise ValueError(f"push {name} must have one value per agent ({n})")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"push {name} must be finite, got {value.tolist()}")
            object.__setattr__(self, name, value)
        for name in ("force_N", "duration_s", "onset_s"):
            if np.any(arrays[name] < 0):
                raise ValueError(f"push {name} must be non-negative, got {arrays[name].tolist()}")

    @property
    def count(self) -> int:
        return len(self.force_N)

    @classmethod
    def single(cls, angle_deg: float, force_N: float, duration_s: float, onset_s: float = 1.0) -> "PushSchedule":
        for name, value in (("angle", angle_deg), ("force", force_N), ("duration", duration_s), ("onset", onset_s)):
            if not math.isfinite(value):
                raise ValueError(f"push {name} must be finite, got {value!r}")
        return cls(np.array([angle_deg]), np.array([force_N]), np.array([onset_s]), np.array([duration_s]))

    @classmethod
    def none(cls, n: int) -> "PushSchedule":
        return cls(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n))

    def active(self, t: float) -> np.ndarray:
        """(N,) whether each push acts at time ``t`` (window [onset, onset + duration)). A tolerance
        far below any step size absorbs the round-off of MuJoCo's accumulated ``data.time``."""
        t = t + TIME_TOLERANCE_S
        return (t >= self.onset_s) & (t < self.onset_s + self.duration_s) & (self.force_N > 0)

    def impulse_Ns(self) -> np.ndarray:
        """(N,) nominal impulse magnitude force x duration."""
        return self.force_N * self.duration_s


def push_forces(schedule: PushSchedule, t: float, headings: np.ndarray) -> np.ndarray:
    """(N, 3) world-frame push force on each agent at time ``t``; ``headings`` (N,) in radians."""
    direction = np.deg2rad(schedule.angle_deg) + headings
    magnitude = schedule.force_N * schedule.active(t)
    return np.stack([magnitude * np.cos(direction), magnitude * np.sin(direction), np.zeros_like(magnitude)], axis=1)


def wrench_at_site(force: np.ndarray, site_pos: np.ndarray, body_com: np.ndarray) -> np.ndarray:
    """(N, 6) ``xfrc_applied`` rows (force, torque about the body CoM) equivalent to ``force`` acting
    at ``site_pos``."""
    r = site_pos - body_com
    # the cross product written out: np.cross costs 28 us per call here, run at every physics step under the GIL
    torque = np.stack([r[:, 1] * force[:, 2] - r[:, 2] * force[:, 1], r[:, 2] * force[:, 0] - r[:, 0] * force[:, 2],
                       r[:, 0] * force[:, 1] - r[:, 1] * force[:, 0]], axis=1)
    return np.concatenate([force, torque], axis=1)
