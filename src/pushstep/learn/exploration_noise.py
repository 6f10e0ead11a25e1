"""Exploration noise with a per-sample scale, on all of it or on its left-right antisymmetric part only.

The collector draws ``xi ~ N(0, I)`` per joint and acts ``mean + std * noise``. With a scale ``k`` per sample
the noise is ``k * xi`` (``EnvConfig.quiet_onset_scale``), or, with the action mirror ``M`` (an orthogonal signed
permutation, ``M M = I``), ``P xi + k (I - P) xi`` where ``P = (I + M) / 2`` projects on the mirror-symmetric
actions (``EnvConfig.quiet_onset_antisymmetric``): the symmetric part keeps the full noise, the part that moves
the left and right sides differently is scaled. Why the antisymmetric part: pushed straight in front or behind,
the noise is what picks a leg in training, so the mean action never learns to pick one (or to recover without
picking: a hop back on both feet, as the shipped policy does), and the evaluation's mean actions fall there.

:func:`behaviour_log_prob` gives PPO the density of an action under the distribution it was drawn from: with
``T = P + k (I - P)`` (eigenvalues 1 and ``k``), ``noise = T xi``, so ``xi = T^-1 z`` for ``z = (a - mean) / std``
and ``log p(a) = sum log N(xi_j; 0, 1) - sum log std_j - n_anti log k`` with ``n_anti`` the dimension of the
antisymmetric subspace (the trace of ``I - P``).
"""
from __future__ import annotations

import math

import numpy as np
import torch

from pushstep.learn.mirror import SignedPermutation


def symmetric_part(z: torch.Tensor, mirror: SignedPermutation) -> torch.Tensor:
    """``P z = (z + M z) / 2``: the mirror-symmetric part of actions or noise ``z (..., J)``."""
    return 0.5 * (z + mirror(z))


def antisymmetric_dimension(mirror: SignedPermutation) -> int:
    """Dimension of the subspace the mirror negates: ``(J - trace M) / 2``."""
    fixed = mirror.index == np.arange(len(mirror.index))
    trace = float((mirror.sign * fixed).sum())
    return int(round((len(mirror.index) - trace) / 2))


def shape_noise(noise: torch.Tensor, scale: torch.Tensor, mirror: SignedPermutation | None) -> torch.Tensor:
    """Standard-normal ``noise (B, J)`` scaled per sample by ``scale (B,)``: all of it (``mirror`` None) or only
    its antisymmetric part."""
    k = scale.to(noise.dtype)[:, None]
    if mirror is None:
        return noise * k
    sym = symmetric_part(noise, mirror)
    return sym + k * (noise - sym)


def behaviour_log_prob(dist: torch.distributions.Normal, actions: torch.Tensor, scale: torch.Tensor | None,
                       mirror: SignedPermutation | None) -> torch.Tensor:
    """(B,) log-density of ``actions`` drawn as ``dist.mean + dist.stddev * shape_noise(xi, scale, mirror)``;
    ``scale`` None: the plain ``dist`` (summed over joints)."""
    if scale is None:
        return dist.log_prob(actions).sum(-1)
    std = dist.stddev
    k = scale.to(std.dtype)
    z = (actions - dist.mean) / std
    if mirror is None:
        xi, log_det = z / k[:, None], z.shape[-1] * torch.log(k)
    else:
        sym = symmetric_part(z, mirror)
        xi, log_det = sym + (z - sym) / k[:, None], antisymmetric_dimension(mirror) * torch.log(k)
    normal = -0.5 * xi.square() - 0.5 * math.log(2 * math.pi)
    return (normal - torch.log(std)).sum(-1) - log_det
