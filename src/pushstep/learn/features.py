"""Discriminator frames: every link's position and orientation over a window, relative to the latest root.

The same pure function (:func:`pose_windows`) turns simulated agents' link poses and reference clips'
forward kinematics into windows, so the discriminator cannot tell them apart by construction details.
Positions are relative to the latest frame's pelvis ground projection (height kept) and rotated by the
inverse of its heading only (as ICCGAN); orientations use the 6D form (two matrix columns) instead of
ICCGAN's quaternions, which avoids the sign ambiguity.
"""
from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from pushstep.body.skeleton import load_humanoid_model, skeleton
from pushstep.learn.observations import express, link_features, root_frame, yaw_of

POSE_FEATURES = 9
"""Per link: position (3) and 6D orientation (6)."""
TURN_FEATURES = 2
"""Per frame, optionally: cos and sin of the root's turn from a reference heading (see :func:`pose_windows`)."""


def pose_windows(pos: np.ndarray, rot: np.ndarray, heading_ref: np.ndarray | None = None) -> np.ndarray:
    """(N, W, B * 9) float32 windows from link positions (N, W, B, 3) and rotations (N, W, B, 3, 3).

    With ``heading_ref`` (N,) (yaw, rad) every frame also gets cos and sin of the root's turn from it
    (N, W, B * 9 + 2): the link features are heading-invariant, so only these let a discriminator see that
    an agent stands turned away from the heading it should keep."""
    origin, frame = root_frame(pos[:, -1, 0], rot[:, -1, 0])
    rel, six = express(origin, frame, pos, rot)
    return _windows(rel, six, rot, heading_ref)


def _windows(rel: np.ndarray, six: np.ndarray, rot: np.ndarray, heading_ref: np.ndarray | None) -> np.ndarray:
    n, w = rel.shape[:2]
    windows = np.concatenate([rel, six], axis=-1).reshape(n, w, -1)
    if heading_ref is not None:
        turn = yaw_of(rot[:, :, 0]) - np.asarray(heading_ref, float).reshape(n, 1)
        windows = np.concatenate([windows, np.cos(turn)[..., None], np.sin(turn)[..., None]], axis=-1)
    return windows.astype(np.float32)


def with_lead_leg(windows: np.ndarray, lead_leg: np.ndarray) -> np.ndarray:
    """``windows`` (N, W, F) with each one's preferred leg ``lead_leg`` (N,) appended to every frame
    (N, W, F + 1), float32."""
    legs = np.broadcast_to(np.asarray(lead_leg, np.float32).reshape(-1, 1, 1), (*windows.shape[:2], 1))
    return np.concatenate([windows.astype(np.float32, copy=False), legs], axis=-1)


def observation_and_windows(pos: np.ndarray, rot: np.ndarray, lin_vel: np.ndarray, ang_vel: np.ndarray,
                            obs_frames: int, heading_ref: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pushstep.learn.observations.observation` of the last ``obs_frames`` frames and
    :func:`pose_windows` (with ``heading_ref``) of all W frames of link histories (N, W, B, ...), computed
    together: both express the links in the latest root frame, so that is done once."""
    w = pos.shape[1]
    if not 1 <= obs_frames <= w:
        raise ValueError(f"obs_frames must be in [1, {w}], got {obs_frames}")
    origin, frame = root_frame(pos[:, -1, 0], rot[:, -1, 0])
    rel, six = express(origin, frame, pos, rot)
    windows = _windows(rel, six, rot, heading_ref)
    k = w - obs_frames
    return link_features(rel[:, k:], six[:, k:], frame, lin_vel[:, k:], ang_vel[:, k:]), windows


def qpos_link_poses(qpos: np.ndarray, model: mujoco.MjModel | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics of (T, 7 + J) single-humanoid configurations: link positions (T, B, 3) and
    rotations (T, B, 3, 3) in skeleton body order."""
    model = load_humanoid_model() if model is None else model
    data = mujoco.MjData(model)
    pos = np.empty((len(qpos), model.nbody - 1, 3))
    rot = np.empty((len(qpos), model.nbody - 1, 3, 3))
    for t, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        pos[t] = data.xpos[1:]
        rot[t] = data.xmat[1:].reshape(-1, 3, 3)
    return pos, rot


def resample(qpos: np.ndarray, fps: float, target_fps: float) -> np.ndarray:
    """Linearly resample (T, 7 + J) configurations from ``fps`` to ``target_fps`` (quaternions renormalised)."""
    if abs(fps - target_fps) < 1e-9:
        return qpos
    times = np.arange(len(qpos)) / fps
    new = np.arange(0.0, times[-1] + 1e-9, 1.0 / target_fps)
    out = np.stack([np.interp(new, times, qpos[:, k]) for k in range(qpos.shape[1])], axis=1)
    out[:, 3:7] /= np.linalg.norm(out[:, 3:7], axis=1, keepdims=True)
    return out


def reference_windows(qpos_clips: Sequence[np.ndarray], fps: Sequence[float], control_hz: float,
                      window: int = 5, heading_refs: Sequence[float] | None = None,
                      lead_legs: Sequence[float] | None = None) -> np.ndarray:
    """All windows (M, W, F) of every clip sampled at the control rate; with ``heading_refs`` (one yaw per
    clip, rad) they carry the turn features of :func:`pose_windows` relative to it. With ``lead_legs`` (one per
    clip: +1 left, -1 right, 0 either) every frame also gets its clip's preferred leg (:func:`with_lead_leg`);
    a clip marked 0 gives its windows twice, once per leg, so for it the leg says nothing."""
    if heading_refs is not None and len(heading_refs) != len(qpos_clips):
        raise ValueError("reference windows: need one reference heading per clip")
    if lead_legs is not None and (len(lead_legs) != len(qpos_clips) or any(leg not in (-1, 0, 1) for leg in lead_legs)):
        raise ValueError("reference windows: lead_legs needs one of +1, -1 or 0 per clip")
    model = load_humanoid_model()
    out = []
    for k, (qpos, clip_fps) in enumerate(zip(qpos_clips, fps)):
        pos, rot = qpos_link_poses(resample(np.asarray(qpos, float), clip_fps, control_hz), model)
        if len(pos) < window:
            continue
        starts = np.arange(len(pos) - window + 1)
        idx = starts[:, None] + np.arange(window)[None, :]
        ref = None if heading_refs is None else np.full(len(starts), float(heading_refs[k]))
        clip_windows = pose_windows(pos[idx], rot[idx], ref)
        if lead_legs is None:
            out.append(clip_windows)
            continue
        for leg in ((1.0, -1.0) if lead_legs[k] == 0 else (float(lead_legs[k]),)):
            out.append(with_lead_leg(clip_windows, np.full(len(clip_windows), leg)))
    if not out:
        raise ValueError(f"reference motions: no clip has {window} frames at {control_hz:g} Hz")
    return np.concatenate(out)


def sway_clips(count: int = 8, seconds: float = 4.0, fps: float = 30.0, seed: int = 0) -> list[np.ndarray]:
    """Stand-in reference motions until the recorded dataset exists: quiet stance with slow ankle/hip sway
    (amplitude up to 2 degrees, 0.2-0.6 Hz), arms swinging slightly. Returns (T, 7 + J) qpos arrays."""
    sk = skeleton()
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * fps)) / fps
    names = ("ankle_dorsi", "hip_flex", "hip_abd", "shoulder_flex", "lumbar_flex")
    clips = []
    for _ in range(count):
        q = np.tile(sk.neutral_qpos, (len(t), 1))
        for name in names:
            amp, freq, phase = np.deg2rad(rng.uniform(0.5, 2.0)), rng.uniform(0.2, 0.6), rng.uniform(0, 2 * np.pi)
            wave = amp * np.sin(2 * np.pi * freq * t + phase)
            for j, joint in enumerate(sk.joint_names):
                if joint.endswith(name):
                    q[:, 7 + j] += wave
        clips.append(q)
    return clips
