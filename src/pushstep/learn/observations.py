"""Policy observations: the past frames of every link's pose and velocity in a heading-aligned root frame.

The frame of an observation is the *latest* root frame: origin at the pelvis ground projection, x axis
along the pelvis heading, z up. Every past frame is expressed in it, so the policy sees motion. Orientations
are the first two columns of the rotation matrix (the continuous "6D" form: no quaternion sign flips).
Optionally (:func:`heading_features`) the start heading as seen from the latest frame is appended: the link
features are heading-invariant by construction, so without it the policy cannot tell how far it has turned.
Optionally the agent's preferred stepping leg follows (:data:`LEAD_LEG_FEATURES`).
All functions are pure and vectorised over a leading agent axis N.
"""
from __future__ import annotations

import numpy as np

LINK_FEATURES = 15
"""Per link and frame: position (3), orientation 6D (6), linear velocity (3), angular velocity (3)."""


HEADING_FEATURES = 2
"""cos and sin of the turn back to the start heading."""

LEAD_LEG_FEATURES = 1
"""The agent's preferred stepping leg, +1 left or -1 right (appended after the heading features)."""


def yaw_of(rotation: np.ndarray) -> np.ndarray:
    """(...,) heading (yaw of the local x axis) of rotation matrices (..., 3, 3)."""
    return np.arctan2(rotation[..., 1, 0], rotation[..., 0, 0])


def yaw_matrix(yaw: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations by ``yaw`` about +z."""
    c, s = np.cos(yaw), np.sin(yaw)
    zero, one = np.zeros_like(yaw), np.ones_like(yaw)
    return np.stack([np.stack([c, -s, zero], -1), np.stack([s, c, zero], -1), np.stack([zero, zero, one], -1)], -2)


def root_frame(root_pos: np.ndarray, root_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heading frame of each agent: origin (N, 3) = pelvis ground projection, rotation (N, 3, 3) = yaw only."""
    origin = root_pos * np.array([1.0, 1.0, 0.0])
    return origin, yaw_matrix(yaw_of(root_rot))


def express(origin: np.ndarray, frame: np.ndarray, pos: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (N, ..., 3) and rotations (N, ..., 3, 3) in the frames (N, 3), (N, 3, 3).
    Returns positions (N, ..., 3) and 6D orientations (N, ..., 6)."""
    n, shape = pos.shape[0], pos.shape[1:-1]
    flat = pos.reshape(n, -1, 3) - origin[:, None, :]
    rel = np.matmul(flat, frame).reshape(pos.shape)  # row vectors: frame^T (pos - origin)
    # Only the first two columns are kept, so only those are computed: frame^T rot[:, :, :2].
    local = np.matmul(frame.transpose(0, 2, 1)[:, None], rot.reshape(n, -1, 3, 3)[..., :2])
    six = local.reshape(n, *shape, 6)
    return rel, six


def rotate(frame: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Vectors (N, ..., 3) expressed in the frames (N, 3, 3)."""
    return np.matmul(vec.reshape(len(vec), -1, 3), frame).reshape(vec.shape)


def observation(pos: np.ndarray, rot: np.ndarray, lin_vel: np.ndarray, ang_vel: np.ndarray) -> np.ndarray:
    """(N, H * B * 15) observation from link histories, oldest frame first: ``pos`` (N, H, B, 3),
    ``rot`` (N, H, B, 3, 3), world velocities ``lin_vel``/``ang_vel`` (N, H, B, 3). Body 0 is the root."""
    origin, frame = root_frame(pos[:, -1, 0], rot[:, -1, 0])
    rel, six = express(origin, frame, pos, rot)
    return link_features(rel, six, frame, lin_vel, ang_vel)


def link_features(rel: np.ndarray, six: np.ndarray, frame: np.ndarray, lin_vel: np.ndarray,
                  ang_vel: np.ndarray) -> np.ndarray:
    """(N, H * B * 15) observation from link poses already :func:`express`-ed in ``frame`` (N, 3, 3) and world
    velocities (N, H, B, 3), which are rotated into it here."""
    features = np.concatenate([rel, six, rotate(frame, lin_vel), rotate(frame, ang_vel)], axis=-1)
    return features.reshape(len(rel), -1).astype(np.float32)


def heading_features(heading: np.ndarray, start_heading: np.ndarray) -> np.ndarray:
    """(N, 2) float32: cos and sin of ``start_heading - heading`` (radians, (N,) each), i.e. the direction the
    agent faced at the start, in its current heading frame. It is the argument of r_heading, which the policy
    could otherwise not observe (and its critic could not predict)."""
    delta = np.asarray(start_heading, float) - np.asarray(heading, float)
    return np.stack([np.cos(delta), np.sin(delta)], axis=1).astype(np.float32)
