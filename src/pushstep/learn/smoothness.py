"""Temporal smoothness of the actor's mean action: a penalty on its second difference along each trajectory.

A policy whose feedback gain is too high at the control rate oscillates on its own: the shipped pretrain
policies shake their ankles at 7.5 Hz (period 4 at 30 Hz) while standing unpushed, and the soles slide. The
reward cannot see this well: exploration noise makes the sampled actions slide the feet 10 times more than the
mean's jitter does. This regulariser acts on the mean action directly, as CAPS does (Mysore et al. 2021,
"Regularizing action policies for smooth control"), but on the second difference
``mu(s_{t+1}) - 2 mu(s_t) + mu(s_{t-1})`` instead of the first: its gain is ``2 - 2 cos(omega)``, 2.0 for a
period-4 oscillation and 0.044 for a 1 Hz push response (the first difference: 1.41 and 0.21), so it taxes the
jitter 45 times more than a step of the same amplitude.

The penalty is the Euclidean norm of that vector (smoothed at 0), not its square as in a first try (session 14,
weight 1 from 233.2M): the push responses' mean actions change far more sharply than the jitter (squared second
difference 2.2 per sample on average against about 0.005 for a jittering stance), so a squared penalty spends
almost all its gradient on the push responses. It stopped the jitter within 0.4M samples and the recoveries with
it (probe success 1.0 -> 0 by 234.2M). A norm gives every sample the same pull whatever its amplitude.
"""
from __future__ import annotations

import numpy as np
import torch


def interior_steps(ends: np.ndarray) -> np.ndarray:
    """Flat indices ``t * N + i`` of the samples whose previous and next steps belong to the same episode.

    ``ends``: ``(T, N)`` bool, step ``t`` ended env ``i``'s episode (fall, turn-out or time-out), so the
    observation of step ``t + 1`` starts a new one. The samples are flattened row-major, as ``(T, N) ->
    (T * N,)``; the neighbours of sample ``b`` are ``b - N`` and ``b + N``.
    """
    ends = np.asarray(ends, dtype=bool)
    if ends.ndim != 2:
        raise ValueError(f"ends must be (T, N), got shape {ends.shape}")
    steps, _ = ends.shape
    interior = np.zeros_like(ends)
    if steps >= 3:
        interior[1:-1] = ~ends[:-2] & ~ends[1:-1]
    return np.flatnonzero(interior)


def quiet_steps(interior: np.ndarray, com_speed: np.ndarray, double_support: np.ndarray,
                max_speed: float) -> np.ndarray:
    """The ``interior`` flat indices (as from :func:`interior_steps`) at which the agent stood still: both feet
    on the ground and its horizontal CoM speed below ``max_speed`` (m/s). ``com_speed`` and ``double_support``
    are ``(T, N)``, flattened the same way. The jitter lives there; a penalty kept off the push responses
    leaves their fast corrections alone (the 0.03-0.3 weights on every sample cost 8 points of survival)."""
    if not (np.isfinite(max_speed) and max_speed > 0):
        raise ValueError(f"max_speed must be positive, got {max_speed!r}")
    still = (np.asarray(com_speed) < max_speed) & np.asarray(double_support, dtype=bool)
    interior = np.asarray(interior, dtype=np.int64)
    return interior[still.reshape(-1)[interior]]


def second_difference_loss(mean_prev: torch.Tensor, mean: torch.Tensor, mean_next: torch.Tensor,
                           eps: float = 0.01) -> torch.Tensor:
    """Norm of the second difference of the mean actions (over action dimensions), ``sqrt(|d|^2 + eps^2) - eps``
    to be smooth at 0, averaged over samples; 0 for actions that change linearly in time."""
    d = mean_next - 2.0 * mean + mean_prev
    return ((d.square().sum(-1) + eps * eps).sqrt() - eps).mean()
