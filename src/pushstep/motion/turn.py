"""Stepping turns in place: a body at rest turns to a new heading by alternating steps about the midpoint
of its feet, the way a person who was pushed round faces back to where they were going.

The push clips never turn, so a discriminator trained on them scores every turn as fake, and an agent that a
push has turned gains nothing by turning back. These clips show the turn back.

Plan: the turn is split into pairs of steps of at most ``max_pair_turn_deg``; in each pair the inside foot
(the left one for a left turn) steps first, rotated about the feet's midpoint, and the other foot follows to
the same heading. The CoP moves to the stance sole before each lift and stays under it during the swing; the
CoM is the linear inverted pendulum's response to that CoP plan, solved as a boundary-value problem (at rest
at both ends, ``x - x''/omega0^2`` = the planned CoP, smoothed by a jerk penalty). The pelvis faces the mean of
the two feet's headings. Each frame is solved in the pelvis-heading frame, where the leg IK's posture prior
(hips beside the CoM) holds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from pushstep.motion.clip import Clip, ClipMeta
from pushstep.motion.ik import SOLE_CENTRE, FootTask, yaw_pitch_matrix
from pushstep.motion.lipm import GRAVITY, Step
from pushstep.body.skeleton import skeleton


@dataclass(frozen=True)
class TurnConfig:
    """Timing and geometry of the stepping turns."""

    turns_deg: tuple[float, ...] = (30.0, -30.0, 60.0, -60.0, 90.0, -90.0, 135.0, -135.0)
    """Turns of the dataset, degrees counter-clockwise (positive: a left turn)."""
    max_pair_turn_deg: float = 45.0
    """Largest heading change per pair of steps (each hip then rotates at most half of it)."""
    hold_start_s: float = 0.6
    """Quiet stance before the first weight shift."""
    transfer_s: float = 0.28
    """Double support in which the CoP moves to the next stance sole."""
    swing_s: float = 0.42
    """Single support: the swing foot lifts, turns and lands."""
    settle_s: float = 0.35
    """Double support in which the CoP returns between the feet after the last step."""
    hold_end_s: float = 1.3
    """Quiet stance at the end."""
    timing_jitter: float = 0.08
    """Relative random change of each duration (seeded per clip)."""
    swing_clearance_m: float = 0.04
    """Peak sole height of a turning step."""
    sample_hz: float = 150.0
    """Rate at which the CoM boundary-value problem is solved (a multiple of the clip rate)."""
    jerk_weight: float = 2e-4
    """Weight of the CoM jerk (m/s^3) against the CoP error (m) in the boundary-value problem."""
    max_cop_error_m: float = 0.03
    """Largest allowed distance between the pendulum's CoP and the planned one (``extra["max_cop_error_m"]``;
    :func:`pushstep.motion.synth.quality_faults` rejects a clip beyond it)."""


def _durations(cfg: TurnConfig, rng: np.random.Generator, n: int) -> np.ndarray:
    return 1.0 + cfg.timing_jitter * rng.uniform(-1.0, 1.0, n)


def turn_steps(turn_deg: float, feet_rest: np.ndarray, cfg: TurnConfig, rng: np.random.Generator
               ) -> tuple[list[Step], list[tuple[float, float]], float]:
    """Steps of a turn by ``turn_deg`` from rest (``feet_rest`` (2, 2): left, right sole centres at heading 0).

    Returns the steps, each step's (start, end) sole yaw in radians, and the time the last step lands."""
    if not math.isfinite(turn_deg) or turn_deg == 0.0:
        raise ValueError(f"turn_deg must be a non-zero number of degrees, got {turn_deg}")
    mid = feet_rest.mean(axis=0)
    offset = feet_rest - mid
    pairs = math.ceil(abs(turn_deg) / cfg.max_pair_turn_deg - 1e-9)
    inside = 0 if turn_deg > 0 else 1
    yaw = [0.0, 0.0]
    where = [feet_rest[0].copy(), feet_rest[1].copy()]
    steps, yaws = [], []
    t = cfg.hold_start_s
    scale = _durations(cfg, rng, 4 * pairs)
    for j in range(pairs):
        heading = math.radians(turn_deg) * (j + 1) / pairs
        rot = np.array([[math.cos(heading), -math.sin(heading)], [math.sin(heading), math.cos(heading)]])
        for k, foot in enumerate((inside, 1 - inside)):
            t += cfg.transfer_s * scale[4 * j + 2 * k]
            land = t + cfg.swing_s * scale[4 * j + 2 * k + 1]
            end = mid + rot @ offset[foot]
            steps.append(Step(foot=foot, t_lift=t, t_land=land, start=where[foot].copy(), end=end, kind="turn"))
            yaws.append((yaw[foot], heading))
            where[foot], yaw[foot] = end, heading
            t = land
    return steps, yaws, t


def _rot2(yaw: float) -> np.ndarray:
    return np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])


def cop_plan(t: np.ndarray, steps: list[Step], yaws: list[tuple[float, float]], feet_rest: np.ndarray,
             com_rest_offset: np.ndarray, com_foot_offset: np.ndarray, transfer_s: float, settle_s: float
             ) -> np.ndarray:
    """Planned CoP (T, 2): at the resting CoM, moving (min-jerk, during each step's ``transfer_s``) to the
    stance sole's balance point, held there through the swing, and back between the feet after the last
    landing (``settle_s``). The offsets are in the heading frame of the sole (or of the feet)."""
    from pushstep.motion.synth import _minjerk

    feet = feet_rest.copy()
    feet_yaw = [0.0, 0.0]
    points = [(0.0, feet.mean(axis=0) + com_rest_offset)]
    for step, (_, yaw_end) in zip(steps, yaws):
        stance = 1 - step.foot
        points.append((step.t_lift - transfer_s, points[-1][1]))
        points.append((step.t_lift, feet[stance] + _rot2(feet_yaw[stance]) @ com_foot_offset))
        feet[step.foot], feet_yaw[step.foot] = step.end, yaw_end
        points.append((step.t_land, points[-1][1]))
    last = steps[-1].t_land
    points.append((last + settle_s, feet.mean(axis=0) + _rot2(yaws[-1][1]) @ com_rest_offset))
    plan = np.empty((len(t), 2))
    plan[:] = points[-1][1]
    for (t0, p0), (t1, p1) in zip(points[:-1], points[1:]):
        inside = (t >= t0) & (t < t1)
        if t1 > t0:
            plan[inside] = p0 + (p1 - p0) * _minjerk((t[inside] - t0) / (t1 - t0))[:, None]
    plan[t < points[0][0]] = points[0][1]
    return plan


def pendulum_com(cop: np.ndarray, dt: float, omega0: float, jerk_weight: float) -> np.ndarray:
    """CoM (T, 2) at rest at both ends whose LIPM CoP ``x - x''/omega0^2`` follows ``cop`` (least squares,
    with a jerk penalty that keeps the solution smooth)."""
    n = len(cop)
    if n < 8:
        raise ValueError("pendulum_com: need at least 8 samples")
    eye = np.eye(n)
    acc = (eye[:-2] - 2 * eye[1:-1] + eye[2:]) / (dt * dt)
    jerk = (eye[3:] - 3 * eye[2:-1] + 3 * eye[1:-2] - eye[:-3]) / dt ** 3
    dyn = eye[1:-1] - acc / (omega0 * omega0)
    # Rest at both ends: the first two and last two samples sit on the planned CoP.
    ends = np.zeros((4, n))
    ends[0, 0] = ends[1, 1] = ends[2, -2] = ends[3, -1] = 1.0
    hard = 1e6
    system = np.vstack([dyn, jerk_weight * jerk, hard * ends])
    out = np.empty_like(cop)
    for axis in range(cop.shape[1]):
        rhs = np.r_[cop[1:-1, axis], np.zeros(n - 3),
                    hard * np.array([cop[0, axis], cop[0, axis], cop[-1, axis], cop[-1, axis]])]
        out[:, axis] = np.linalg.lstsq(system, rhs, rcond=None)[0]
    return out


def implied_cop(com: np.ndarray, dt: float, omega0: float) -> np.ndarray:
    """The LIPM CoP ``x - x''/omega0^2`` of a sampled CoM path (interior samples)."""
    acc = (com[2:] - 2 * com[1:-1] + com[:-2]) / (dt * dt)
    return com[1:-1] - acc / (omega0 * omega0)


def turn_name(turn_deg: float) -> str:
    """``turn_l030`` (left, counter-clockwise) or ``turn_r135``."""
    return f"turn_{'l' if turn_deg > 0 else 'r'}{int(round(abs(turn_deg))):03d}"


def synthesize_turn(turn_deg: float, cfg: TurnConfig = TurnConfig(), synth=None, seed: int = 0) -> Clip:
    """One deterministic stepping turn by ``turn_deg`` (degrees, + left); ``synth`` is the
    :class:`pushstep.motion.synth.SynthConfig` whose body, pendulum and IK settings it shares."""
    from pushstep.motion.synth import (SYNTH_VERSION, SynthConfig, _ClipBuilder, _feet_rest, _minjerk, upper_body,
                                       upper_body_qpos)

    synth = SynthConfig() if synth is None else synth
    rng = np.random.default_rng([seed, 7, int(round(turn_deg * 10)) % 3600])
    balance = synth.balance
    omega0 = math.sqrt(GRAVITY / balance.com_height_m)
    feet_rest = _feet_rest()
    steps, yaws, last_land = turn_steps(turn_deg, feet_rest, cfg, rng)
    per_frame = int(round(cfg.sample_hz / synth.fps))
    dt = 1.0 / (per_frame * synth.fps)
    n_frames = int(math.ceil((last_land + cfg.settle_s + cfg.hold_end_s) * synth.fps)) + 1
    t_fine = np.arange((n_frames - 1) * per_frame + 1) * dt
    cop = cop_plan(t_fine, steps, yaws, feet_rest, np.array(balance.com_rest_offset),
                   np.array(balance.com_foot_offset), cfg.transfer_s, cfg.settle_s)
    com_fine = pendulum_com(cop, dt, omega0, cfg.jerk_weight)
    cop_error = float(np.linalg.norm(implied_cop(com_fine, dt, omega0) - cop[1:-1], axis=1).max())
    vel_fine = np.gradient(com_fine, dt, axis=0)
    acc_fine = np.gradient(vel_fine, dt, axis=0)
    t, com = t_fine[::per_frame], com_fine[::per_frame]

    # Sole poses per frame (world) and the pelvis heading: the mean of the two soles' yaws.
    n = len(t)
    sole = np.tile(feet_rest, (n, 1, 1))
    sole_yaw = np.zeros((n, 2))
    lift = np.zeros((n, 2))
    free = np.zeros((n, 2))
    for step, (yaw0, yaw1) in zip(steps, yaws):
        u = np.clip((t - step.t_lift) / (step.t_land - step.t_lift), 0.0, 1.0)
        h = _minjerk((u - 0.1) / 0.8)
        after = t > step.t_lift
        sole[after, step.foot] = step.start + (step.end - step.start) * h[after, None]
        sole_yaw[after, step.foot] = yaw0 + (yaw1 - yaw0) * h[after]
        swinging = (t > step.t_lift) & (t < step.t_land)
        arc = 16 * u * u * (1 - u) ** 2
        lift[swinging, step.foot] = cfg.swing_clearance_m * arc[swinging]
        free[swinging, step.foot] = arc[swinging]
    heading = sole_yaw.mean(axis=1)

    # Upper body from the CoM motion expressed in the pelvis-heading frame.
    c, s = np.cos(heading), np.sin(heading)

    def local(v: np.ndarray) -> np.ndarray:
        return np.stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1]], axis=1)

    acc, vel = local(acc_fine[::per_frame]), local(vel_fine[::per_frame])
    foot_x = np.stack([local(sole[:, f] - com)[:, 0] for f in (0, 1)], axis=1)
    arm_gain = 1.0 + synth.jitter * rng.uniform(-0.1, 0.1)
    upper = upper_body(t, acc, vel, foot_x, False, 0.0, synth, arm_gain)
    sk = skeleton()
    speed = np.linalg.norm(vel, axis=1)
    pelvis_z = sk.neutral_qpos[2] - synth.crouch_m * np.clip(speed / 0.6, 0.0, 1.0)

    builder = _ClipBuilder(replace(synth, swing_clearance_m=cfg.swing_clearance_m))
    qpos = upper_body_qpos(upper, n)
    leg = np.isin(np.arange(sk.dof), builder.ik.leg_joints)
    q_world = sk.neutral_qpos.copy()
    for k in range(n):
        rot = _rot2(heading[k])
        # Warm start: the previous frame's solution seen from this frame's pelvis heading.
        q = q_world.copy()
        q[:2] = rot.T @ q_world[:2]
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, np.array([math.cos(-heading[k] / 2), 0.0, 0.0, math.sin(-heading[k] / 2)]),
                           q_world[3:7])
        q[3:7] = quat
        tasks, swinging = [], []
        for foot in (0, 1):
            target = np.r_[rot.T @ sole[k, foot], lift[k, foot]]
            orientation = yaw_pitch_matrix(sole_yaw[k, foot] - heading[k], 0.0)
            f = free[k, foot]
            tasks.append(FootTask(SOLE_CENTRE, target, orientation, rotation_weight=1.0 - 0.97 * f,
                                  position_weight=1.0 - 0.95 * f))
            if lift[k, foot] > 0.0:
                swinging.append(foot)
        q[7:] = np.where(leg, q[7:], qpos[k, 7:])
        com_local = rot.T @ com[k]
        pz = builder._reachable_pelvis_height(tasks, com_local, pelvis_z[k])
        q = builder._solve(q, tasks, com_local, pz, tuple(swinging))
        q_world = q.copy()
        q_world[:2] = rot @ q[:2]
        mujoco.mju_mulQuat(quat, np.array([math.cos(heading[k] / 2), 0.0, 0.0, math.sin(heading[k] / 2)]), q[3:7])
        q_world[3:7] = quat
        qpos[k] = q_world
    meta = ClipMeta(source=f"{SYNTH_VERSION} seed={seed}",
                    extra={"kind": "turn", "turn_deg": float(turn_deg), "target_heading_deg": float(turn_deg),
                           "steps": [st.to_dict() for st in steps],
                           "step_yaws_deg": [[math.degrees(a), math.degrees(b)] for a, b in yaws],
                           "max_cop_error_m": round(cop_error, 4), "com_height_m": balance.com_height_m,
                           "planned_com_xy": np.round(com, 4).tolist()})
    return Clip(fps=synth.fps, root_pos=qpos[:, :3], root_quat=qpos[:, 3:7], joint_angles=qpos[:, 7:],
                meta=meta, name=turn_name(turn_deg))
