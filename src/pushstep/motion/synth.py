"""The generated push-recovery dataset: pendulum-driven CoM, planned steps, leg IK, trunk and arm rules.

Per clip: quiet stance -> push on the upper back -> ankle/hip strategy and, when the XCoM leaves the
base of support, a recovery step beyond it (:mod:`pushstep.motion.lipm`) -> a closing step -> quiet
stance. Stepping turns in place (:mod:`pushstep.motion.turn`) join them. The legs are solved by :class:`pushstep.motion.ik.LegIK` so the stance soles stay put; the
trunk leans with the CoM acceleration (hip strategy), the head keeps the gaze level, and the arms
either rise forward to shoulder height (wall ahead and the push sends the body toward it) or
counter-swing against the stepping leg and counterbalance the CoM velocity.
"""
from __future__ import annotations

import itertools
import math
import os
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from pushstep.body.skeleton import load_humanoid_model, skeleton
from pushstep.io.atomic import write_json
from pushstep.motion.clip import Clip, ClipMeta, load_clip, save_clip
from pushstep.motion.ik import SOLE_CENTRE, TOE_LINE, FootTask, IKConfig, LegIK, yaw_pitch_matrix
from pushstep.motion.lipm import BalanceConfig, BalanceTrajectory, simulate_push
from pushstep.motion.turn import TurnConfig, synthesize_turn

SYNTH_VERSION = "synth:v5"
SHORT_PUSH_S = 0.2
"""Duration of the short pushes (clip names without a duration field are these)."""


@dataclass(frozen=True)
class SynthConfig:
    """What the dataset contains and how its motions are shaped."""

    fps: float = 30.0
    """Frame rate of the clips."""
    angles_deg: tuple[float, ...] = (0, 45, 90, 135, 180, 225, 270, 315)
    """Push directions relative to facing (0 forward, 90 left)."""
    forces_N: tuple[float, ...] = (70, 110, 150, 200)
    """Push force levels."""
    walls: tuple[bool, ...] = (False, True)
    """Variants without and with the wall ahead."""
    push_durations_s: tuple[float, ...] = (SHORT_PUSH_S, 1.0)
    """Push durations of the grid: short shoves (0.2 s, impulse 14-40 N s) and sustained pushes as in
    training and evaluation (1.0 s, 70-200 N s). A sustained push that the step planner cannot stop within
    its recovery steps (``BalanceTrajectory.captured``) yields no clip; the index lists it as uncaptured."""
    onset_s: float = 0.6
    """Quiet stance before the push."""
    wall_distance_m: float = 1.0
    """Wall plane distance ahead of the initial CoM projection."""
    balance: BalanceConfig = field(default_factory=BalanceConfig)
    """Pendulum, CoP and step-planning parameters."""
    turns: TurnConfig = field(default_factory=TurnConfig)
    """Stepping turns in place that join the dataset (:mod:`pushstep.motion.turn`; ``turns_deg = ()``: none)."""
    ik: IKConfig = field(default_factory=IKConfig)
    """Leg IK weights."""
    lean_deg_per_mss: float = 3.0
    """Trunk flexion per m/s^2 of CoM acceleration (hip strategy)."""
    max_lean_deg: float = 15.0
    """Largest trunk lean."""
    crouch_m: float = 0.04
    """Pelvis drop while the body moves fast (knees flex during recovery)."""
    swing_clearance_m: float = 0.05
    """Swing-foot lift for a zero-length step; grows with step length."""
    arm_raise_deg: float = 85.0
    """Shoulder flexion of arms raised toward the wall."""
    arm_counter_deg_per_m: float = 40.0
    """Counter-swing: shoulder flexion per metre of fore-aft foot separation."""
    arm_balance_deg_per_ms: float = 35.0
    """Arms move opposite to the CoM velocity (degrees per m/s)."""
    hand_wall_clearance_m: float = 0.03
    """Fingertips stop this far before the wall (elbows flex to brace)."""
    leg_reach_m: float = 0.925
    """Hip-to-sole distance the pelvis target allows (full extension is 0.93 m; keep a little knee bend).
    0.925 m gives a quiet stance of knee 12, hip 5, ankle 6 deg, near the humanoid's neutral pose, as in human
    quiet standing. v1's 0.90 m (knee 30 deg) let the discriminator tell any upright policy from the clips
    by posture alone, so r_imit sat at -1 (issue 4)."""
    hip_half_width_m: float = 0.09
    """Lateral hip offset from the CoM used for that reach."""
    hip_below_pelvis_m: float = 0.032
    """Hip joints below the pelvis origin (humanoid.xml)."""
    foot_tolerance_m: float = 1e-3
    """IK foot/CoM residual accepted before the pelvis is lowered and the frame solved again."""
    crossing_clearance_m: float = 0.2
    """A crossover swing passes this far (sole centres, fore-aft) in front of or behind the stance foot, so
    that the swing leg goes around the stance leg."""
    jitter: float = 1.0
    """Scale of the seeded per-clip variation (0 gives identical timing for every seed)."""
    max_stance_sliding_m: float = 0.015
    """Quality gate of :func:`build_dataset`: a clip whose stance feet slide further is left out (the shoves
    slide < 2 mm; the longest sustained-push steps pivot the stance sole by ~1 cm)."""
    max_foot_penetration_m: float = 0.01
    """Quality gate: a clip whose soles sink deeper is left out."""
    max_com_plan_deviation_m: float = 0.08
    """Quality gate: a clip whose CoM strays further from the pendulum's is left out. The leg IK keeps soles
    flat, so it cannot follow the widest split stances (a long step of a sustained push) and lags the plan."""


def _minjerk(s: np.ndarray | float) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


def _lowpass(x: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """Causal first-order low-pass along axis 0."""
    out = np.empty_like(x)
    a = dt / (tau + dt)
    acc = x[0].copy()
    for i in range(len(x)):
        acc = acc + a * (x[i] - acc)
        out[i] = acc
    return out


def _feet_rest() -> np.ndarray:
    model = load_humanoid_model()
    data = mujoco.MjData(model)
    data.qpos[:] = skeleton().neutral_qpos
    mujoco.mj_kinematics(model, data)
    return np.array([(data.xpos[b] + data.xmat[b].reshape(3, 3) @ SOLE_CENTRE)[:2]
                     for b in (model.body("left_foot").id, model.body("right_foot").id)])


def _ramp(t: np.ndarray, start: float, length: float) -> np.ndarray:
    return _minjerk((t - start) / length)


def upper_body(t: np.ndarray, acc: np.ndarray, vel: np.ndarray, foot_x: np.ndarray, wall_mode: bool,
               release_s: float, cfg: SynthConfig, arm_gain: float) -> dict[str, np.ndarray]:
    """Trunk, head and arm angles (radians) per frame; ``foot_x`` is (T, 2) fore-aft sole positions."""
    rad = np.deg2rad
    lean = np.clip(cfg.lean_deg_per_mss * acc, -cfg.max_lean_deg, cfg.max_lean_deg)
    out = {"lumbar_flex": rad(0.6 * lean[:, 0]), "thorax_flex": rad(0.4 * lean[:, 0]),
           "lumbar_lateral": rad(0.6 * lean[:, 1]), "thorax_lateral": rad(0.4 * lean[:, 1]),
           "neck_flex": rad(-0.5 * lean[:, 0]), "neck_lateral": rad(-0.5 * lean[:, 1])}
    sym = np.clip(-cfg.arm_balance_deg_per_ms * arm_gain * vel[:, 0], -25.0, 40.0)
    sep = foot_x[:, 0] - foot_x[:, 1]
    counter = cfg.arm_counter_deg_per_m * arm_gain * sep
    flex = {"left": sym - counter, "right": sym + counter}
    abd = {"left": 6.0 + 40.0 * arm_gain * np.maximum(0.0, -vel[:, 1]),
           "right": 6.0 + 40.0 * arm_gain * np.maximum(0.0, vel[:, 1])}
    act = np.zeros_like(t)
    if wall_mode:
        act = _ramp(t, cfg.onset_s + 0.15, 0.35) * (1.0 - _ramp(t, release_s, 0.8))
    for side in ("left", "right"):
        f = (1 - act) * flex[side] + act * cfg.arm_raise_deg
        a = (1 - act) * abd[side] + act * 10.0
        elbow = (1 - act) * (8.0 + 0.3 * np.maximum(flex[side], 0.0)) + act * 20.0
        out[f"{side}_shoulder_flex"], out[f"{side}_shoulder_abd"] = rad(f), rad(a)
        out[f"{side}_elbow_flex"] = rad(elbow)
    out["_wall_activation"] = act
    return out


def upper_body_qpos(upper: dict[str, np.ndarray], frames: int) -> np.ndarray:
    """(frames, 7 + J) neutral configurations with the joint angles of :func:`upper_body` set (within limits)."""
    sk = skeleton()
    qpos = np.tile(sk.neutral_qpos, (frames, 1))
    for name, values in upper.items():
        if not name.startswith("_"):
            lo, hi = sk.joint_range[sk.joint_index(name)]
            qpos[:, 7 + sk.joint_index(name)] = np.clip(values, lo + 1e-4, hi - 1e-4)
    return qpos


def crossing_detour(start: np.ndarray, end: np.ndarray, stance: np.ndarray, foot: int, clearance: float) -> float:
    """Fore-aft detour (m, + forward) at mid-swing that takes a crossing swing foot around the stance leg.

    A step crosses when the swing sole (``foot`` 0 = left) changes sides of the ``stance`` sole. Along the
    straight path, where it passes the stance sole's lane, the swing sole must be ``clearance`` in front of it
    (behind it when the step lands behind); the detour, scaled by sin(pi h) over the swing, adds what is
    missing. Zero for a step that does not cross."""
    side = 1.0 if foot == 0 else -1.0
    before, after = side * (start[1] - stance[1]), side * (end[1] - stance[1])
    if not (before > 0.0 > after or before < 0.0 < after):
        return 0.0
    h = before / (before - after)  # path fraction where the swing sole passes the stance sole's lane
    sign = 1.0 if end[0] >= stance[0] else -1.0
    passing = sign * (start[0] + (end[0] - start[0]) * h - stance[0])
    return sign * max(clearance - passing, 0.0) / math.sin(math.pi * min(max(h, 0.15), 0.85))


class _ClipBuilder:
    """Turns a balance trajectory into joint angles frame by frame."""

    def __init__(self, cfg: SynthConfig):
        self.cfg = cfg
        self.ik = LegIK(cfg.ik)
        self.model = self.ik.model
        self.sk = skeleton()
        self.hand_ids = [self.model.body(n).id for n in ("left_hand", "right_hand")]

    def _reachable_pelvis_height(self, tasks: list[FootTask], com: np.ndarray, pelvis_z: float) -> float:
        """Lower the pelvis target so that both hips (beside the CoM) reach their sole targets."""
        cfg = self.cfg
        for side, task in zip((1.0, -1.0), tasks):
            hip = com + np.array([0.0, side * cfg.hip_half_width_m])
            dist = float(np.linalg.norm(task.target[:2] - hip))
            reach = cfg.leg_reach_m
            height = task.target[2] + math.sqrt(max(reach * reach - dist * dist, 0.0))
            pelvis_z = min(pelvis_z, height + cfg.hip_below_pelvis_m)
        return pelvis_z

    def _solve(self, q: np.ndarray, tasks: list[FootTask], com: np.ndarray, pelvis_z: float,
               swinging: tuple[int, ...] = ()) -> np.ndarray:
        # Near full leg extension the soft pelvis-height task can pull a sole off its target; lower
        # the pelvis target until the feet are exact.
        best, best_err = q, np.inf
        for drop in (0.0, 0.03, 0.06, 0.1):
            sol, err = self.ik.solve(q, tasks, com, pelvis_z - drop, np.eye(3), reset_legs=swinging)
            if err < best_err:
                best, best_err = sol, err
            if err < self.cfg.foot_tolerance_m:
                break
        self.ik._forward(best)
        return best

    def _foot_pose(self, data: mujoco.MjData, foot: int) -> tuple[np.ndarray, float]:
        body = self.ik.foot_ids[foot]
        rot = data.xmat[body].reshape(3, 3)
        centre = data.xpos[body] + rot @ SOLE_CENTRE
        return centre, math.atan2(-rot[2, 0], rot[0, 0])

    def _fingertips_x(self, data: mujoco.MjData) -> float:
        tips = [data.xpos[h] + data.xmat[h].reshape(3, 3) @ np.array([0.0, 0.0, -0.16]) for h in self.hand_ids]
        return max(p[0] for p in tips)

    def build(self, traj: BalanceTrajectory, upper: dict[str, np.ndarray], wall_x: float | None,
              t: np.ndarray, com: np.ndarray, pelvis_z: np.ndarray) -> np.ndarray:
        cfg, sk, ik = self.cfg, self.sk, self.ik
        n = len(t)
        qpos = upper_body_qpos(upper, n)
        swing_start: dict[int, tuple[np.ndarray, float]] = {}
        feet_now = traj.feet_rest.copy()
        q = sk.neutral_qpos.copy()
        steps = traj.steps
        elbow_idx = [7 + sk.joint_index(f"{s}_elbow_flex") for s in ("left", "right")]
        flex_idx = [7 + sk.joint_index(f"{s}_shoulder_flex") for s in ("left", "right")]
        eps = 1e-6
        for k in range(n):
            tk = t[k]
            tasks: list[FootTask] = []
            swinging: list[int] = []
            for foot in (0, 1):
                active = [s for s in steps if s.foot == foot and s.t_lift + eps < tk < s.t_land - eps]
                done = [s for s in steps if s.foot == foot and s.t_land - eps <= tk]
                if done:
                    feet_now[foot] = done[-1].end
                if active:
                    s = active[0]
                    if foot not in swing_start:
                        swing_start[foot] = self._foot_pose(ik.data, foot) if k else (np.r_[s.start, 0.0], 0.0)
                    start, pitch0 = swing_start[foot]
                    u = (tk - s.t_lift) / (s.t_land - s.t_lift)
                    h = _minjerk((u - 0.1) / 0.8)
                    settle = 1.0 - _minjerk(u / 0.4)
                    length = float(np.linalg.norm(s.end - start[:2]))
                    lift = (cfg.swing_clearance_m + 0.08 * length) * 16 * u * u * (1 - u) ** 2
                    around = crossing_detour(start[:2], s.end, feet_now[1 - foot], foot, cfg.crossing_clearance_m)
                    target = np.r_[start[:2] + (s.end - start[:2]) * h + np.array([around * math.sin(math.pi * h), 0.0]),
                                   start[2] * settle + lift]
                    # Mid-swing the foot may tilt (e.g. toes down in a backward step); it lands flat.
                    free = 16 * u * u * (1 - u) ** 2
                    tasks.append(FootTask(SOLE_CENTRE, target, yaw_pitch_matrix(0.0, pitch0 * settle),
                                          rotation_weight=1.0 - 0.97 * free, position_weight=1.0 - 0.95 * free))
                    swinging.append(foot)
                    continue
                swing_start.pop(foot, None)
                other_down = not any(s.foot == 1 - foot and s.t_lift + eps < tk < s.t_land - eps for s in steps)
                ahead = (com[k] - feet_now[foot]) @ np.array([1.0, 0.0])
                if other_down and ahead > 0.12:
                    toe = np.r_[feet_now[foot] + np.array([TOE_LINE[0] - SOLE_CENTRE[0], 0.0]), 0.0]
                    tasks.append(FootTask(TOE_LINE, toe, np.eye(3), heel_up=True))
                else:
                    tasks.append(FootTask(SOLE_CENTRE, np.r_[feet_now[foot], 0.0], np.eye(3)))
            q[7:] = np.where(np.isin(np.arange(sk.dof), ik.leg_joints), q[7:], qpos[k, 7:])
            pz = self._reachable_pelvis_height(tasks, com[k], pelvis_z[k])
            q = self._solve(q, tasks, com[k], pz, tuple(swinging))
            if wall_x is not None and upper["_wall_activation"][k] > 0:
                limit = wall_x - cfg.hand_wall_clearance_m
                if self._fingertips_x(ik.data) > limit:
                    base = q.copy()
                    lo_b, hi_b = 0.0, 1.0
                    for _ in range(10):
                        mid = 0.5 * (lo_b + hi_b)
                        trial = base.copy()
                        trial[elbow_idx] = np.minimum(base[elbow_idx] + mid * np.deg2rad(110), np.deg2rad(149))
                        trial[flex_idx] = base[flex_idx] - mid * np.deg2rad(30)
                        ik._forward(trial)
                        if self._fingertips_x(ik.data) > limit:
                            lo_b = mid
                        else:
                            hi_b = mid
                    q[elbow_idx] = np.minimum(base[elbow_idx] + hi_b * np.deg2rad(110), np.deg2rad(149))
                    q[flex_idx] = base[flex_idx] - hi_b * np.deg2rad(30)
                    q = self._solve(q, tasks, com[k], pz, tuple(swinging))
            qpos[k] = q
        return qpos


class UncapturedPush(ValueError):
    """The step planner could not bring the pushed body back to rest (no recovery to record)."""


def _is_short(duration_s: float) -> bool:
    return int(round(duration_s * 1000)) == int(round(SHORT_PUSH_S * 1000))


def clip_name(angle_deg: float, force_N: float, wall: bool, duration_s: float = SHORT_PUSH_S) -> str:
    """``push_a{angle}_f{force}[_{ms}ms]_{open|wall}``; the duration field is left out for short pushes."""
    span = "" if _is_short(duration_s) else f"_{int(round(duration_s * 1000)):04d}ms"
    return f"push_a{int(round(angle_deg)) % 360:03d}_f{int(round(force_N)):03d}{span}_{'wall' if wall else 'open'}"


def synthesize_clip(angle_deg: float, force_N: float, wall: bool, cfg: SynthConfig = SynthConfig(),
                    seed: int = 0, duration_s: float = SHORT_PUSH_S) -> Clip:
    """One deterministic push-recovery clip; raises :class:`UncapturedPush` where the plan does not recover."""
    if not duration_s > 0.0:
        raise ValueError(f"duration_s must be positive, got {duration_s}")
    key = [seed, int(round(angle_deg * 10)) % 3600, int(round(force_N * 10)), int(wall)]
    if not _is_short(duration_s):
        key.append(int(round(duration_s * 1000)))  # short clips keep the seeds they had before sustained ones
    rng = np.random.default_rng(key)
    j = cfg.jitter
    balance = replace(cfg.balance, fps=cfg.fps,
                      reaction_delay_s=cfg.balance.reaction_delay_s + j * rng.uniform(-0.005, 0.005),
                      xcom_offset_m=cfg.balance.xcom_offset_m + j * rng.uniform(-0.01, 0.01))
    preferred_foot = int(rng.integers(2))
    arm_gain = 1.0 + j * rng.uniform(-0.1, 0.1)
    feet_rest = _feet_rest()
    com0 = feet_rest.mean(axis=0) + np.array(balance.com_rest_offset)
    wall_x = float(com0[0] + cfg.wall_distance_m) if wall else None
    traj = simulate_push(angle_deg, force_N, duration_s, cfg.onset_s, balance, feet_rest, preferred_foot, wall_x)
    if not traj.captured:
        raise UncapturedPush(f"{clip_name(angle_deg, force_N, wall, duration_s)}: the planner's "
                             f"{balance.max_recovery_steps} recovery steps do not stop the body")
    per_frame = int(round(balance.sample_hz / cfg.fps))
    dt = 1.0 / balance.sample_hz
    acc = _lowpass(traj.com_acc, dt, 0.08)[::per_frame]
    vel = _lowpass(traj.com_vel, dt, 0.12)[::per_frame]
    t = traj.t[::per_frame]
    com = traj.com[::per_frame]
    foot_x = np.tile(feet_rest[:, 0], (len(t), 1))
    for s in traj.steps:
        u = np.clip((t - s.t_lift) / (s.t_land - s.t_lift), 0.0, 1.0)
        moving = t > s.t_lift
        foot_x[moving, s.foot] = s.start[0] + (s.end[0] - s.start[0]) * _minjerk(u[moving])
    toward_wall = wall and math.cos(math.radians(angle_deg)) > 0.3
    last_land = max([s.t_land for s in traj.steps], default=cfg.onset_s + 0.6)
    release = max(last_land + 0.4, cfg.onset_s + 1.2)
    upper = upper_body(t, acc, vel, foot_x, toward_wall, release, cfg, arm_gain)
    sk = skeleton()
    speed = np.linalg.norm(vel, axis=1)
    pelvis_z = sk.neutral_qpos[2] - cfg.crouch_m * np.clip(speed / 0.6, 0.0, 1.0)
    qpos = _ClipBuilder(cfg).build(traj, upper, wall_x, t, com, pelvis_z)
    meta = ClipMeta(push_angle_deg=float(angle_deg), force_N=float(force_N), duration_s=float(duration_s),
                    onset_s=cfg.onset_s, wall_distance_m=cfg.wall_distance_m if wall else None,
                    source=f"{SYNTH_VERSION} seed={seed}",
                    extra={"steps": [s.to_dict() for s in traj.steps], "wall_x": wall_x,
                           "arms_raised": bool(toward_wall), "com_height_m": balance.com_height_m,
                           "xcom_offset_m": balance.xcom_offset_m,
                           "planned_com_xy": np.round(com, 4).tolist()})
    return Clip(fps=cfg.fps, root_pos=qpos[:, :3], root_quat=qpos[:, 3:7], joint_angles=qpos[:, 7:],
                meta=meta, name=clip_name(angle_deg, force_N, wall, duration_s))


def build_dataset(out_dir: str | os.PathLike, cfg: SynthConfig = SynthConfig(), seed: int = 0,
                  progress=None) -> list[Path]:
    """Write every clip of the grid that recovers and passes :func:`quality_faults` to ``out_dir``, plus
    ``index.json`` (which also lists the uncaptured and the rejected combinations), then the stepping turns of
    ``cfg.turns``; returns the clip paths."""
    out = Path(out_dir)
    paths, index, uncaptured, rejected = [], [], [], []
    combos = list(itertools.product(cfg.walls, cfg.push_durations_s, cfg.angles_deg, cfg.forces_N))
    total = len(combos) + len(cfg.turns.turns_deg)
    for done, (wall, duration, angle, force) in enumerate(combos, start=1):
        push = {"push_angle_deg": angle, "force_N": force, "duration_s": duration, "wall": wall}
        try:
            clip = synthesize_clip(angle, force, wall, cfg, seed, duration)
        except UncapturedPush:
            uncaptured.append(push)
            name = clip_name(angle, force, wall, duration) + " (uncaptured, skipped)"
        else:
            faults = quality_faults(clip, cfg)
            if faults:
                rejected.append({**push, "faults": faults})
                name = f"{clip.name} (rejected: {', '.join(faults)})"
            else:
                path = save_clip(out / f"{clip.name}.npz", clip)
                paths.append(path)
                index.append({"file": path.name, **push, "frames": clip.n_frames})
                name = clip.name
        if progress is not None:
            progress(done, total, name)
    for done, turn in enumerate(cfg.turns.turns_deg, start=len(combos) + 1):
        clip = synthesize_turn(turn, cfg.turns, cfg, seed)
        faults = quality_faults(clip, cfg)
        if faults:
            rejected.append({"turn_deg": turn, "faults": faults})
            name = f"{clip.name} (rejected: {', '.join(faults)})"
        else:
            path = save_clip(out / f"{clip.name}.npz", clip)
            paths.append(path)
            index.append({"file": path.name, "turn_deg": turn, "frames": clip.n_frames})
            name = clip.name
        if progress is not None:
            progress(done, total, name)
    write_json(out / "index.json", {"source": f"{SYNTH_VERSION} seed={seed}", "clips": index,
                                    "uncaptured": uncaptured, "rejected": rejected})
    return paths


def quality_faults(clip: Clip, cfg: SynthConfig = SynthConfig()) -> list[str]:
    """Which of the config's quality gates ``clip`` fails (empty: it may join the dataset)."""
    from pushstep.motion.check import check_clip

    report = check_clip(clip)
    faults = []
    if report["max_stance_foot_sliding_m"] > cfg.max_stance_sliding_m:
        faults.append(f"stance sliding {report['max_stance_foot_sliding_m']:.3f} m")
    if report["max_foot_penetration_m"] > cfg.max_foot_penetration_m:
        faults.append(f"penetration {report['max_foot_penetration_m']:.3f} m")
    deviation = report["max_com_plan_deviation_m"]
    if deviation is not None and deviation > cfg.max_com_plan_deviation_m:
        faults.append(f"CoM off the plan by {deviation:.3f} m")
    cop_error = clip.meta.extra.get("max_cop_error_m")
    if cop_error is not None and cop_error > cfg.turns.max_cop_error_m:
        faults.append(f"CoP off the plan by {cop_error:.3f} m")
    if report["any_nan"]:
        faults.append("NaN")
    return faults


def shipped_dataset_dir() -> Path:
    """Where the generated dataset ships inside the package."""
    return Path(str(resources.files("pushstep") / "data" / "motions"))


def clip_paths(directory: str | os.PathLike | None = None) -> list[Path]:
    directory = shipped_dataset_dir() if directory is None else Path(directory)
    paths = sorted(directory.glob("*.npz"))
    if not paths:
        raise ValueError(f"{directory}: no .npz clips (build them with `pushstep motions build --out DIR`)")
    return paths


def load_dataset(directory: str | os.PathLike | None = None) -> list[Clip]:
    """All clips of a dataset directory (the shipped one by default)."""
    return [load_clip(p) for p in clip_paths(directory)]
