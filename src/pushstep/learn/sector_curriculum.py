"""A force ceiling per push direction (``EnvConfig.sector_curriculum``).

The curriculum's F_max is one number for every direction, and it climbs on the survival of all directions
pooled. The within-budget policies survive 0.93-1.00 of the pushes off the sagittal line while they fall from
most pushes straight behind or in front, so F_max reaches 250 N on the strength of the sides, and from then on the
sagittal pushes are mostly beyond what the policy can recover from: those episodes end in a fall whatever it
does there, and teach little. Here each equal sector of the push-angle range keeps its own ceiling, stepped up
and down by its own episodes as F_max is by all of them; a push's force is drawn up to the smaller of the two.
These pure functions do the drawing and the stepping; the environment keeps the counts.
"""

from __future__ import annotations

import numpy as np


def capped_forces(force: np.ndarray, low: float, high: float, ceiling: np.ndarray) -> np.ndarray:
    """Forces drawn uniformly in [low, high] moved to uniform in [low, c], c = ``ceiling`` clipped to
    [low, high], by the affine map that keeps ``low`` (so the random stream is the uncapped one's; a ceiling at or
    above ``high`` leaves the draw exactly as it was); zero forces (episodes without a push) stay zero."""
    force = np.asarray(force, dtype=float)
    if high <= low:
        return force.copy()
    c = np.clip(np.asarray(ceiling, dtype=float), low, high)
    moved = np.where(c >= high, force, low + (force - low) * (c - low) / (high - low))
    return np.where(force > 0, moved, force)


def step_ceilings(ceilings: np.ndarray, fell: np.ndarray, survived: np.ndarray, episodes: int, threshold: float,
                  lower: float, step_N: float, start_N: float, final_N: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each sector that has counted ``episodes`` finished episodes moves its ceiling one ``step_N`` up (survival
    >= ``threshold``, at most ``final_N``) or down (survival < ``lower``, at least ``start_N``) and starts
    counting again. Returns new (ceilings, fell, survived) arrays."""
    ceilings = np.array(ceilings, dtype=float)
    fell, survived = np.array(fell, dtype=int), np.array(survived, dtype=int)
    total = fell + survived
    due = total >= episodes
    rate = np.divide(survived, total, out=np.zeros(len(total)), where=total > 0)
    ceilings = np.where(due & (rate >= threshold), np.minimum(ceilings + step_N, final_N), ceilings)
    ceilings = np.where(due & (rate < lower), np.maximum(ceilings - step_N, start_N), ceilings)
    fell[due], survived[due] = 0, 0
    return ceilings, fell, survived
