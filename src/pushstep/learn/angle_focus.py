"""Push directions drawn where the policy falls (``EnvConfig.angle_focus_share``).

Uniform push directions give every direction the same practice, however well the policy already handles it.
The shipped policies survive 0.97-1.0 of the Table-1 pushes from the sides and the front but only ~0.7 of
those from behind, so most of the training signal goes where little is left to learn. These pure functions
keep a running fall rate per equal sector of the push-angle range and draw a share of the pushes from the
sectors in proportion to it (plus a floor, so no sector is ever left out); the rest stay uniform.
"""

from __future__ import annotations

import numpy as np


def sector_of(angle_deg: np.ndarray, low_deg: float, high_deg: float, sectors: int) -> np.ndarray:
    """Index (0 .. sectors-1) of the equal sector of [low, high) that holds each angle (angles outside the
    range are wrapped by 360 deg first, then clipped)."""
    width = (high_deg - low_deg) / sectors
    if width <= 0:
        return np.zeros(np.shape(angle_deg), dtype=int)
    offset = np.asarray(angle_deg, dtype=float) - low_deg
    if high_deg - low_deg >= 360.0 - 1e-9:
        offset = np.mod(offset, 360.0)
    return np.clip((offset // width).astype(int), 0, sectors - 1)


def update_fall_rates(rates: np.ndarray, sector: np.ndarray, fell: np.ndarray, memory: float) -> np.ndarray:
    """Exponential running fall rate per sector: each finished episode moves its sector's rate by
    ``memory * (fell - rate)`` (episodes of one call apply one after another; returns a new array)."""
    rates = np.array(rates, dtype=float)
    for k, f in zip(np.asarray(sector, dtype=int), np.asarray(fell, dtype=float)):
        rates[k] += memory * (f - rates[k])
    return rates


def focus_probabilities(rates: np.ndarray, floor: float) -> np.ndarray:
    """Probability of each sector in the focused draw: proportional to ``rate + floor`` (uniform while every
    rate is equal, e.g. at the start)."""
    weights = np.maximum(np.asarray(rates, dtype=float), 0.0) + floor
    total = weights.sum()
    return np.full(len(weights), 1.0 / len(weights)) if total <= 0 else weights / total


def sample_angles(rng: np.random.Generator, count: int, low_deg: float, high_deg: float, rates: np.ndarray,
                  share: float, floor: float) -> np.ndarray:
    """``count`` push angles: with probability ``share`` each from a sector drawn by
    :func:`focus_probabilities` (uniform inside it), otherwise uniform in [low, high). ``share`` 0 draws
    exactly what ``rng.uniform(low, high, count)`` draws."""
    uniform = rng.uniform(low_deg, high_deg, count)
    if share <= 0:
        return uniform
    sectors = len(rates)
    width = (high_deg - low_deg) / sectors
    picked = rng.choice(sectors, size=count, p=focus_probabilities(rates, floor))
    focused = low_deg + (picked + rng.random(count)) * width
    return np.where(rng.random(count) < share, focused, uniform)
