"""Reference state initialisation: episode start states taken from the reference clips.

Starting some episodes from frames of the reference motions (DeepMimic's "RSI") shows the policy the
states it must learn to handle, including mid-step and moving ones, long before its own exploration
would reach them. Each state is a clip frame with its velocity (central finite difference of the
configurations, ``mj_differentiatePos``), its root placed relative to the clip's first frame so that a
wall clip's wall stays where it was when the clip was made.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from pushstep.body.skeleton import load_humanoid_model
from pushstep.learn.observations import yaw_of


@dataclass(frozen=True)
class ReferenceStates:
    """K start states; arrays have a leading axis of K."""

    qpos: np.ndarray
    """(K, 7 + J) configurations; root x, y relative to the clip's first frame."""
    qvel: np.ndarray
    """(K, 6 + J) generalised velocities (MuJoCo convention: root linear velocity in the world frame,
    angular velocity in the root frame)."""
    heading0: np.ndarray
    """(K,) the reference of the heading-deviation reward (yaw, rad): the heading of the clip's first frame, or
    the clip's target heading where it has one (a turning clip: the heading it turns to)."""
    wall: np.ndarray
    """(K,) the clip was made with a wall ahead."""
    turning: np.ndarray | None = None
    """(K,) the frame belongs to a turning clip (a stepping turn in place); None: no frame does."""
    push_left_s: np.ndarray | None = None
    """(K,) seconds the clip's push still acts after the frame (0: the frame is not under a push); None: no frame
    is (the frames inside a push are left out unless asked for, :func:`reference_states`)."""
    push_angle_deg: np.ndarray | None = None
    """(K,) world direction of that push, degrees counter-clockwise from +x (0 pushes along +x); NaN where none."""
    push_force_N: np.ndarray | None = None
    """(K,) that push's force, newtons; 0 where none."""

    def __len__(self) -> int:
        return int(self.qpos.shape[0])

    @property
    def pushed(self) -> np.ndarray:
        """(K,) the frame is under its clip's push, which an episode started from it continues."""
        if self.push_left_s is None:
            return np.zeros(len(self), dtype=bool)
        return self.push_left_s > 0


def yaw_of_quat(quat: np.ndarray) -> float:
    """Heading (yaw, rad) of a root quaternion (w, x, y, z)."""
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, float))
    return float(yaw_of(mat.reshape(3, 3)))


def clip_heading_reference(clip) -> float:
    """The heading (yaw, rad) a clip's motion is judged against: its target heading where its metadata has
    one (``extra["target_heading_deg"]``, relative to the first frame: a turning clip), else its first frame's."""
    first = yaw_of_quat(clip.qpos[0, 3:7])
    target = clip.meta.extra.get("target_heading_deg")
    return first if target is None else first + math.radians(float(target))


def clip_lead_legs(clips: Sequence) -> list[float]:
    """Per clip, the leg it steps with first where that was a free choice: +1 left, -1 right, else 0 (either).

    A choice is free where the dataset's clips pushed from the same direction step first with the left foot in
    some and the right in others (ours: straight in front and behind); pushed sideways, the push decides the
    leg, so those clips, clips that take no step, and clips without push or step metadata (turns, BVH
    imports) get 0. The first step is ``meta.extra["steps"][0]["foot"]`` (``left`` / ``right``)."""
    def direction_and_first_foot(clip) -> tuple[float, str] | None:
        steps = clip.meta.extra.get("steps") or []
        if not steps or clip.meta.push_angle_deg is None:
            return None
        return round(float(clip.meta.push_angle_deg) % 360.0, 3), steps[0].get("foot")

    firsts = [direction_and_first_foot(clip) for clip in clips]
    feet_by_direction: dict[float, set[str]] = {}
    for first in filter(None, firsts):
        feet_by_direction.setdefault(first[0], set()).add(first[1])
    return [{"left": 1.0, "right": -1.0}.get(first[1], 0.0) if first and len(feet_by_direction[first[0]]) > 1 else 0.0
            for first in firsts]


def reference_states(qpos_clips: Sequence[np.ndarray], fps: Sequence[float], walls: Sequence[bool],
                     pushed_s: Sequence[tuple[float, float] | None] | None = None,
                     target_headings: Sequence[float | None] | None = None,
                     turning: Sequence[bool] | None = None,
                     push_forces: Sequence[tuple[float, float] | None] | None = None) -> ReferenceStates:
    """Every interior frame (first and last excluded: no central difference) of every clip, except the frames
    inside the clip's push interval ``pushed_s[i] = (start, end)`` seconds: their pose balances a force the
    training env does not apply (a body leaning into a sustained push falls back without it). With
    ``push_forces[i] = (angle_deg, force_N)`` of each clip's push (angle in its first frame's heading frame, 0
    pushing forward; None: no push) those frames are kept, and an episode started from one is pushed on for the
    rest of the interval (:attr:`ReferenceStates.push_left_s`): the steps a clip takes while it is pushed are
    start states too.

    ``target_headings[i]`` (yaw, rad, or None) replaces the first frame's heading as the reward's reference: an
    episode started mid-turn is then rewarded for completing the turn, not for undoing it. ``turning[i]`` marks
    a turning clip (:attr:`ReferenceStates.turning`)."""
    model = load_humanoid_model()
    qs, vs, h0, ws, ts = [], [], [], [], []
    pushed_s = pushed_s if pushed_s is not None else [None] * len(qpos_clips)
    target_headings = target_headings if target_headings is not None else [None] * len(qpos_clips)
    if len(pushed_s) != len(qpos_clips):
        raise ValueError("reference states: need one push interval (or None) per clip")
    if len(target_headings) != len(qpos_clips):
        raise ValueError("reference states: need one target heading (or None) per clip")
    turning = turning if turning is not None else [False] * len(qpos_clips)
    if len(turning) != len(qpos_clips):
        raise ValueError("reference states: need one turning flag per clip")
    keep_pushed = push_forces is not None
    push_forces = push_forces if keep_pushed else [None] * len(qpos_clips)
    if len(push_forces) != len(qpos_clips):
        raise ValueError("reference states: need one push (or None) per clip")
    left_s, angles, forces = [], [], []
    for qpos, clip_fps, wall, interval, target, turns, push in zip(qpos_clips, fps, walls, pushed_s, target_headings,
                                                                   turning, push_forces):
        qpos = np.asarray(qpos, float)
        if len(qpos) < 3:
            continue
        if qpos.shape[1] != model.nq:
            raise ValueError(f"reference states: clip has {qpos.shape[1]} configuration values, the body {model.nq}")
        vel = np.empty((len(qpos) - 2, model.nv))
        for k in range(1, len(qpos) - 1):
            mujoco.mj_differentiatePos(model, vel[k - 1], 2.0 / clip_fps, qpos[k - 1], qpos[k + 1])
        q = qpos[1:-1].copy()
        q[:, :2] -= qpos[0, :2]
        keep = np.ones(len(q), dtype=bool)
        t = np.arange(1, len(qpos) - 1) / clip_fps
        left = np.zeros(len(q))
        if interval is not None:
            inside = (t >= interval[0]) & (t <= interval[1])
            if push is not None:
                left = np.where(inside, interval[1] - t, 0.0)
            else:
                keep = ~inside
        angle = np.nan if push is None else math.degrees(yaw_of_quat(qpos[0, 3:7])) + float(push[0])
        left_s.append(left[keep])
        angles.append(np.where(left[keep] > 0, angle, np.nan))
        forces.append(np.where(left[keep] > 0, 0.0 if push is None else float(push[1]), 0.0))
        qs.append(q[keep])
        vs.append(vel[keep])
        heading = yaw_of_quat(qpos[0, 3:7]) if target is None else float(target)
        h0.append(np.full(int(keep.sum()), heading))
        ws.append(np.full(int(keep.sum()), bool(wall)))
        ts.append(np.full(int(keep.sum()), bool(turns)))
    if not qs:
        raise ValueError("reference states: no clip has 3 frames")
    pushed = (np.concatenate(left_s), np.concatenate(angles), np.concatenate(forces)) if keep_pushed else (None,) * 3
    return ReferenceStates(np.concatenate(qs), np.concatenate(vs), np.concatenate(h0), np.concatenate(ws),
                           np.concatenate(ts), *pushed)


def clip_states(clips: Sequence, keep_pushed: bool = False) -> ReferenceStates:
    """Start states of :class:`pushstep.motion.clip.Clip` objects (wall flag, push interval and target heading,
    ``extra["target_heading_deg"]`` relative to the first frame's heading, from their metadata); with
    ``keep_pushed`` the frames under a push too, with the push (:func:`reference_states`)."""
    targets = [None if c.meta.extra.get("target_heading_deg") is None else clip_heading_reference(c) for c in clips]
    forces = [None if c.meta.push_angle_deg is None or c.meta.force_N is None
              else (float(c.meta.push_angle_deg), float(c.meta.force_N)) for c in clips]
    return reference_states([c.qpos for c in clips], [c.fps for c in clips],
                            [c.meta.wall_distance_m is not None for c in clips],
                            [c.meta.push_interval_s for c in clips], targets,
                            [c.meta.extra.get("kind") == "turn" for c in clips],
                            push_forces=forces if keep_pushed else None)


def packaged_reference_states() -> ReferenceStates:
    """Start states from the packaged reference dataset (``pushstep/data/motions``)."""
    from pushstep.motion.synth import load_dataset

    return clip_states(load_dataset())
