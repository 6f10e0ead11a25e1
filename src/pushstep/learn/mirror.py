"""Left-right mirror images of observations and actions (reflection through the agent's sagittal plane).

The humanoid and the push task are mirror-symmetric: reflecting a state through the heading frame's x-z plane
(y -> -y) and swapping left and right gives another valid state, and the mirrored actions drive it along the
mirrored trajectory (tested in the physics). A policy that recovers from a push at angle theta should do the
mirror image at -theta; :func:`symmetry_loss` asks the actor for exactly that (Yu, Turk and Liu 2018,
"Learning symmetric and low-energy locomotion").

Every map is a signed permutation of the features, ``x'[..., i] = sign[i] * x[..., index[i]]``, so it works on
numpy arrays and torch tensors alike:
- joints: left_* <-> right_* (anatomical names: positive is the named motion on either side); the lateral-bend
  and axial-rotation joints of the trunk and neck change sign;
- link positions and linear velocities: (x, -y, z); angular velocities (pseudo-vectors): (-x, y, -z);
- link orientations R -> S R S with S = diag(1, -1, 1), on the two stored columns (6D form);
- the heading features (cos, sin of the turn back to the start heading): (cos, -sin).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import torch

from pushstep.body.skeleton import skeleton
from pushstep.learn.observations import HEADING_FEATURES, LEAD_LEG_FEATURES, LINK_FEATURES

_REFLECT = np.array([1.0, -1.0, 1.0])
_PSEUDO = np.array([-1.0, 1.0, -1.0])
# 6D = rows of R[:, :2] flattened: (R00, R01, R10, R11, R20, R21); S R S scales R_ij by s_i s_j.
_SIX = np.array([_REFLECT[i] * _REFLECT[j] for i in range(3) for j in range(2)])
_SIGN_FLIPPING_JOINTS = ("_lateral", "_rot")
"""Midline joints whose angle changes sign in the mirror (lumbar, thorax, neck lateral bend and rotation)."""


@dataclass(frozen=True)
class SignedPermutation:
    """``x'[..., i] = sign[i] * x[..., index[i]]``."""

    index: np.ndarray
    """(D,) source feature of every output feature."""
    sign: np.ndarray
    """(D,) +1 or -1."""

    def __call__(self, x):
        if isinstance(x, torch.Tensor):
            return x[..., torch.as_tensor(self.index)] * torch.as_tensor(self.sign, dtype=x.dtype)
        return x[..., self.index] * self.sign.astype(np.asarray(x).dtype, copy=False)


def _swap_side(name: str) -> str:
    for a, b in (("left_", "right_"), ("right_", "left_")):
        if name.startswith(a):
            return b + name[len(a):]
    return name


@lru_cache(maxsize=None)
def action_mirror() -> SignedPermutation:
    """Mirror of normalised actions / PD targets relative to the neutral pose (J,)."""
    names = list(skeleton().joint_names)
    index = np.array([names.index(_swap_side(n)) for n in names])
    sign = np.array([-1.0 if (not n.startswith(("left_", "right_")) and n.endswith(_SIGN_FLIPPING_JOINTS)) else 1.0
                     for n in names])
    return SignedPermutation(index, sign)


@lru_cache(maxsize=None)
def observation_mirror(frames: int, heading: bool, lead_leg: bool = False) -> SignedPermutation:
    """Mirror of :func:`pushstep.learn.observations.observation` vectors of ``frames`` frames, with the
    heading features after them if ``heading`` and the preferred leg last if ``lead_leg`` (the mirror image
    of a left-footed agent is right-footed)."""
    bodies = list(skeleton().body_names)
    body_index = np.array([bodies.index(_swap_side(b)) for b in bodies])
    per_link_sign = np.concatenate([_REFLECT, _SIX, _REFLECT, _PSEUDO])
    assert len(per_link_sign) == LINK_FEATURES
    index, sign = [], []
    for frame in range(frames):
        for b in range(len(bodies)):
            start = (frame * len(bodies) + body_index[b]) * LINK_FEATURES
            index.extend(range(start, start + LINK_FEATURES))
            sign.extend(per_link_sign)
    if heading:
        start = frames * len(bodies) * LINK_FEATURES
        index.extend([start, start + 1])
        sign.extend([1.0, -1.0])
        assert HEADING_FEATURES == 2
    if lead_leg:
        index.append(len(index))
        sign.append(-1.0)
        assert LEAD_LEG_FEATURES == 1
    return SignedPermutation(np.array(index), np.array(sign))


def mirror_qpos(qpos: np.ndarray, origin_y: np.ndarray | float = 0.0) -> np.ndarray:
    """Mirror image (..., 7 + J) of single-humanoid configurations through the plane y = ``origin_y``."""
    out = np.array(qpos, dtype=float, copy=True)
    out[..., 1] = 2.0 * np.asarray(origin_y) - out[..., 1]
    out[..., 4] *= -1.0  # quaternion (w, x, y, z) of S R S: (w, -x, y, -z)
    out[..., 6] *= -1.0
    out[..., 7:] = action_mirror()(np.asarray(qpos, float)[..., 7:])
    return out


def mirror_qvel(qvel: np.ndarray) -> np.ndarray:
    """Mirror image (..., 6 + J) of single-humanoid velocities (free joint: linear, then angular)."""
    out = np.array(qvel, dtype=float, copy=True)
    out[..., :3] *= _REFLECT
    out[..., 3:6] *= _PSEUDO
    out[..., 6:] = action_mirror()(np.asarray(qvel, float)[..., 6:])
    return out


def symmetry_loss(actor, obs: torch.Tensor, obs_mirror: SignedPermutation, mean: torch.Tensor | None = None) -> torch.Tensor:
    """Squared distance (summed over action dimensions, averaged over the batch) between the actor's mean
    action and the mirror of its mean action on the mirrored observation; 0 for a mirror-symmetric policy.
    ``mean``: the actor's mean on ``obs`` if already computed."""
    mean = actor.distribution(obs).mean if mean is None else mean
    mirrored = actor.distribution(obs_mirror(obs)).mean
    return (mean - action_mirror()(mirrored)).square().sum(-1).mean()
