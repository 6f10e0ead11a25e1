"""Props that share the floor with the agents: static walls and a moving (kinematic) wall."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Wall:
    """A static wall: a vertical slab whose near face passes through ``point`` facing ``normal``."""

    point: tuple[float, float]
    """A point (x, y) of the wall's near face on the floor, metres."""
    normal: tuple[float, float]
    """Horizontal direction from the wall towards the agents (normalised on use)."""
    width: float = 6.0
    """Length of the wall along the floor, metres."""
    height: float = 2.2
    """Height, metres."""
    thickness: float = 0.1
    """Thickness, metres."""

    def __post_init__(self) -> None:
        for name in ("width", "height", "thickness"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"wall {name} must be positive, got {value!r}")
        if np.linalg.norm(self.normal) == 0:
            raise ValueError("wall normal must be non-zero")


def wall_ahead(distance: float, position=(0.0, 0.0), heading: float = 0.0, **kwargs) -> Wall:
    """A wall ``distance`` metres in front of an agent standing at ``position`` facing ``heading``."""
    if not math.isfinite(distance) or distance <= 0:
        raise ValueError(f"wall distance must be positive, got {distance!r}")
    forward = np.array([math.cos(heading), math.sin(heading)])
    point = np.asarray(position, dtype=float) + distance * forward
    return Wall(point=tuple(point), normal=tuple(-forward), **kwargs)


@dataclass(frozen=True)
class MovingWall:
    """A kinematic wall (a mocap body) that advances along ``normal`` with a piecewise-linear speed
    profile; it pushes whatever it meets with the contact solver's force, and is not pushed back."""

    start_point: tuple[float, float]
    """Near-face point (x, y) at t = 0, metres."""
    normal: tuple[float, float]
    """Direction of travel, which is also the direction its near face looks (towards the agents)."""
    speed_times: tuple[float, ...] = (0.0, 1.0, 3.0, 3.5)
    """Knot times of the speed profile, seconds (increasing)."""
    speed_values: tuple[float, ...] = (0.0, 0.6, 0.6, 0.0)
    """Speed at each knot, m/s; linear in between, held after the last knot."""
    width: float = 8.0
    """Length of the wall, metres."""
    height: float = 2.0
    """Height, metres."""
    thickness: float = 0.2
    """Thickness, metres."""

    def __post_init__(self) -> None:
        times, speeds = np.asarray(self.speed_times, float), np.asarray(self.speed_values, float)
        if times.shape != speeds.shape or times.ndim != 1 or len(times) < 1:
            raise ValueError("moving wall speed_times and speed_values must be equal-length lists")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(speeds))):
            raise ValueError("moving wall speed profile must be finite")
        if np.any(np.diff(times) <= 0):
            raise ValueError("moving wall speed_times must increase")
        if np.linalg.norm(self.normal) == 0:
            raise ValueError("moving wall normal must be non-zero")

    def speed(self, t: float) -> float:
        return float(np.interp(t, self.speed_times, self.speed_values))

    def travel(self, t: float) -> float:
        """Distance covered by time ``t`` (exact integral of the piecewise-linear speed)."""
        times = np.asarray(self.speed_times, float)
        speeds = np.asarray(self.speed_values, float)
        knots = np.concatenate([[0.0], times[(times > 0) & (times < t)], [t]]) if t > 0 else np.array([0.0, 0.0])
        values = np.interp(knots, times, speeds)
        return float(np.trapezoid(values, knots))

    def direction(self) -> np.ndarray:
        n = np.asarray(self.normal, float)
        return n / np.linalg.norm(n)


@dataclass(frozen=True)
class Props:
    """All props of a scene."""

    walls: tuple[Wall, ...] = field(default_factory=tuple)
    """Static walls."""
    moving_walls: tuple[MovingWall, ...] = field(default_factory=tuple)
    """Kinematic walls driven by their speed profiles."""
