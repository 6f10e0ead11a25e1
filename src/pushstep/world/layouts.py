"""Where agents stand: planar positions (N, 2) and headings (N,) for each kind of formation.

Headings are radians about +z, 0 facing +x. Every layout is deterministic given its seed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

BODY_RADIUS_M = 0.2
"""Half the shoulder breadth: the smallest horizontal radius one standing person occupies."""
MIN_CENTRE_DISTANCE_M = 0.36
"""Closest two pelvis centres may be placed (a shoulder-to-chest squeeze); crowds denser than this refuse."""


@dataclass(frozen=True)
class Layout:
    """Agent placements produced by one of the layout functions."""

    positions: np.ndarray
    """(N, 2) pelvis positions on the floor, metres."""
    headings: np.ndarray
    """(N,) facing directions, radians about +z (0 = +x)."""
    kind: str
    """Name of the layout function that made it."""

    @property
    def count(self) -> int:
        return len(self.positions)


def _check_count(name: str, n: int) -> None:
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"{name} must be a positive integer, got {n!r}")


def _check_positive(name: str, value: float) -> None:
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")


def single(heading: float = 0.0) -> Layout:
    return Layout(np.zeros((1, 2)), np.array([heading], dtype=float), "single")


def line(n: int, spacing: float, heading: float = 0.0) -> Layout:
    """``n`` agents one behind the other along their common heading, ``spacing`` metres between
    successive pelvis centres; agent 0 is the rearmost (the one pushed in the line experiment)."""
    _check_count("agents", n)
    _check_positive("spacing", spacing)
    direction = np.array([math.cos(heading), math.sin(heading)])
    positions = np.arange(n)[:, None] * spacing * direction
    return Layout(positions, np.full(n, float(heading)), "line")


def column(n: int = 3, spacing: float = 0.6, heading: float = 0.0) -> Layout:
    """A column (queue): agents one behind the other, all facing along the column."""
    out = line(n, spacing, heading)
    return Layout(out.positions - out.positions.mean(axis=0), out.headings, "column")


def line_abreast(n: int = 3, spacing: float = 0.6, heading: float = 0.0) -> Layout:
    """Agents side by side (shoulder to shoulder), all facing ``heading``; centred on the origin."""
    _check_count("agents", n)
    _check_positive("spacing", spacing)
    lateral = np.array([-math.sin(heading), math.cos(heading)])
    offsets = (np.arange(n) - (n - 1) / 2.0) * spacing
    return Layout(offsets[:, None] * lateral, np.full(n, float(heading)), "line_abreast")


def crowd(n: int, density: float | None = None, area: tuple[float, float] | None = None,
          jitter: float = 0.1, heading: float = 0.0, heading_jitter_deg: float = 15.0,
          seed: int = 0) -> Layout:
    """``n`` agents on a jittered hexagonal lattice at ``density`` persons/m^2, or filling a
    rectangle ``area`` = (width, depth) metres. ``jitter`` is the positional noise as a fraction of
    the lattice spacing; positions never come closer than ``MIN_CENTRE_DISTANCE_M``.
    """
    _check_count("agents", n)
    if (density is None) == (area is None):
        raise ValueError("crowd: give exactly one of density or area")
    if area is not None:
        width, depth = (float(a) for a in area)
        _check_positive("area", width)
        _check_positive("area", depth)
        density = n / (width * depth)
    _check_positive("density", float(density))
    if not 0.0 <= jitter < 0.5:
        raise ValueError(f"jitter must be in [0, 0.5), got {jitter!r}")
    # Hexagonal packing: each person holds a cell of area sqrt(3)/2 * a^2.
    spacing = math.sqrt(2.0 / (math.sqrt(3.0) * density))
    if spacing * (1.0 - 2.0 * jitter) < MIN_CENTRE_DISTANCE_M:
        max_density = 2.0 / (math.sqrt(3.0) * (MIN_CENTRE_DISTANCE_M / (1.0 - 2.0 * jitter)) ** 2)
        raise ValueError(
            f"density {density:.2f} persons/m^2 cannot be held (at most {max_density:.2f} with jitter {jitter})")
    columns = max(1, int(math.ceil(math.sqrt(n * 2.0 / math.sqrt(3.0)))))
    rows = int(math.ceil(n / columns))
    index = np.arange(n)
    row, col = index // columns, index % columns
    x = (col + 0.5 * (row % 2)) * spacing
    y = row * spacing * math.sqrt(3.0) / 2.0
    rng = np.random.default_rng(seed)
    noise = rng.uniform(-jitter, jitter, size=(n, 2)) * spacing
    positions = np.stack([x, y], axis=1) + noise
    positions -= positions.mean(axis=0)
    c, s = math.cos(heading), math.sin(heading)
    positions = positions @ np.array([[c, s], [-s, c]])
    headings = heading + np.deg2rad(heading_jitter_deg) * rng.uniform(-1, 1, size=n)
    del rows
    return Layout(positions, headings, "crowd")


def grid(n: int, spacing: float = 6.0, heading: float = 0.0) -> Layout:
    """``n`` agents on a square grid ``spacing`` metres apart: isolated worlds sharing one model
    (batched training and evaluation)."""
    _check_count("agents", n)
    _check_positive("spacing", spacing)
    side = int(math.ceil(math.sqrt(n)))
    index = np.arange(n)
    positions = np.stack([index % side, index // side], axis=1).astype(float) * spacing
    return Layout(positions, np.full(n, float(heading)), "grid")


LAYOUTS = {"single": single, "grid": grid, "line": line, "column": column, "line_abreast": line_abreast, "crowd": crowd}


def make_layout(kind: str, **kwargs) -> Layout:
    """Build a layout by name (``single``, ``line``, ``column``, ``line_abreast``, ``crowd``)."""
    if kind not in LAYOUTS:
        raise ValueError(f"layout: unknown layout {kind!r} (choose from {', '.join(LAYOUTS)})")
    return LAYOUTS[kind](**kwargs)
