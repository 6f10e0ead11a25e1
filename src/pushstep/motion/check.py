"""Physical plausibility of reference clips, measured from their forward kinematics alone.

Feet: penetration (soles below z = 0), sliding (a sole corner in contact moving horizontally),
steps (a foot's lowest sole corner leaving and regaining the ground). Steps that move the foot along
the push and ahead of the other foot are recovery steps; for each, the margin by which the landing
sole centre lies beyond the extrapolated CoM (Hof et al. 2010) along the push is reported. In a recovery of
several steps (a held push, a crossover step) the early steps may land short of the XCoM (a negative margin:
another step is needed); the last recovery step, the one the body comes to rest on, must land beyond it.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pushstep.body.skeleton import skeleton
from pushstep.motion.clip import Clip, clip_kinematics, load_clip
from pushstep.motion.lipm import GRAVITY


@dataclass(frozen=True)
class CheckConfig:
    """Thresholds of the dataset check."""

    contact_height_m: float = 0.005
    """A sole corner below this height is in contact."""
    lift_height_m: float = 0.01
    """A foot whose lowest corner is above this is in the air (a step)."""
    min_step_m: float = 0.03
    """Smaller foot displacements along the push are not steps."""
    ahead_m: float = 0.05
    """A recovery step lands at least this far ahead of the other foot along the push."""
    limit_tolerance_rad: float = 1e-6
    """Joint angles this far beyond a limit count as violations."""


def _heading(clip: Clip, frame: int = 0) -> float:
    """Root heading (yaw, rad) at ``frame``."""
    w, x, y, z = clip.root_quat[frame]
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _start_heading(clip: Clip) -> float:
    return _heading(clip, 0)


def _heading_left(clip: Clip, frame: int = 0) -> np.ndarray:
    """Horizontal unit vector to the left of the root heading at ``frame``."""
    h = _heading(clip, frame)
    return np.array([-math.sin(h), math.cos(h)])


def _push_direction(clip: Clip) -> np.ndarray | None:
    angle = clip.meta.push_angle_deg
    if angle is None:
        return None
    a = _start_heading(clip) + math.radians(angle)
    return np.array([math.cos(a), math.sin(a)])


def _sliding(site_pos: np.ndarray, contact_height: float) -> float:
    """Largest horizontal drift of any sole corner from where its current contact began."""
    worst = 0.0
    for s in range(site_pos.shape[1]):
        p = site_pos[:, s]
        down = p[:, 2] < contact_height
        anchor = None
        for t in range(len(p)):
            if not down[t]:
                anchor = None
                continue
            if anchor is None:
                anchor = p[t, :2]
            worst = max(worst, float(np.linalg.norm(p[t, :2] - anchor)))
    return worst


def _steps(sole: np.ndarray, cfg: CheckConfig) -> list[tuple[int, int, int]]:
    """(foot, lift frame, land frame) for every flight of each foot; sole is (T, 2, 4, 3)."""
    out = []
    for foot in range(2):
        low = sole[:, foot, :, 2].min(axis=1)
        air = low > cfg.lift_height_m
        t = 0
        while t < len(air):
            if air[t]:
                start = t
                while t < len(air) and air[t]:
                    t += 1
                if t < len(air) and start > 0:
                    land = t
                    while land < len(air) and low[land] > cfg.contact_height_m:
                        land += 1
                    if land < len(air):
                        out.append((foot, start - 1, land))
            t += 1
    return sorted(out, key=lambda s: s[2])


def check_clip(clip: Clip, cfg: CheckConfig = CheckConfig()) -> dict:
    """Per-clip measures (see module docstring); all lengths in metres."""
    kin = clip_kinematics(clip)
    sk = skeleton()
    sole_ids = [i for i, n in enumerate(kin.site_names) if "_sole_" in n]
    sole = kin.site_pos[:, sole_ids].reshape(len(clip.times), 2, 4, 3)  # left corners then right
    lo, hi = sk.joint_range[:, 0], sk.joint_range[:, 1]
    q = clip.joint_angles
    violations = int(np.sum((q < lo - cfg.limit_tolerance_rad) | (q > hi + cfg.limit_tolerance_rad)))
    omega0 = math.sqrt(GRAVITY / kin.com[0, 2])
    xcom = kin.com[:, :2] + kin.com_vel[:, :2] / omega0
    centre = sole[..., :2].mean(axis=2)  # (T, 2, 2)
    d = _push_direction(clip)
    steps, margins = [], []
    for foot, lift, land in _steps(sole, cfg):
        disp = centre[land, foot] - centre[lift, foot]
        # Crossed: the left sole lands right of the right sole (or the reverse), across the root's heading then.
        crossed = bool((centre[land, 0] - centre[land, 1]) @ _heading_left(clip, land) < 0)
        record = {"foot": ["left", "right"][foot], "lift_s": lift / clip.fps, "land_s": land / clip.fps,
                  "length_m": float(np.linalg.norm(disp)), "recovery": False, "crossover": crossed}
        if d is not None:
            ahead = (centre[land, foot] - centre[land, 1 - foot]) @ d
            record["recovery"] = bool(disp @ d > cfg.min_step_m and ahead > cfg.ahead_m)
            if record["recovery"]:
                record["xcom_margin_m"] = float((centre[land, foot] - xcom[land]) @ d)
                margins.append(record["xcom_margin_m"])
        steps.append(record)
    recovery = [s for s in steps if s["recovery"]]
    onset = clip.meta.onset_s
    return {
        "name": clip.name,
        "push_angle_deg": clip.meta.push_angle_deg,
        "force_N": clip.meta.force_N,
        "duration_s": clip.meta.duration_s,
        "impulse_Ns": clip.meta.impulse_Ns,
        "wall": clip.meta.wall_distance_m is not None,
        "frames": clip.n_frames,
        "max_foot_penetration_m": float(max(0.0, -sole[..., 2].min())),
        "max_stance_foot_sliding_m": _sliding(kin.site_pos[:, sole_ids], cfg.contact_height_m),
        "joint_limit_violations": violations,
        "steps": steps,
        "recovery_steps": len(recovery),
        "crossover_steps": sum(s["crossover"] for s in steps),
        "turn_deg": math.degrees(math.remainder(_heading(clip, clip.n_frames - 1) - _start_heading(clip), math.tau)),
        "step_length_m": recovery[0]["length_m"] if recovery else 0.0,
        "step_onset_after_push_s": (recovery[0]["lift_s"] - onset) if recovery and onset is not None else None,
        "xcom_margin_m": min(margins) if margins else None,
        "final_xcom_margin_m": margins[-1] if margins else None,
        "any_nan": bool(not np.all(np.isfinite(kin.pos))),
        "max_com_plan_deviation_m": _plan_deviation(clip, kin.com),
    }


def _plan_deviation(clip: Clip, com: np.ndarray) -> float | None:
    """Largest horizontal distance between the clip's CoM and the pendulum's (generated clips only)."""
    plan = clip.meta.extra.get("planned_com_xy")
    if plan is None or len(plan) != len(com):
        return None
    return float(np.linalg.norm(com[:, :2] - np.asarray(plan), axis=1).max())


def _monotone(pairs: list[tuple[float, float]]) -> bool:
    pairs = sorted(pairs)
    return all(b[1] >= a[1] - 1e-9 for a, b in zip(pairs, pairs[1:]))


def check_clips(clips: list[Clip], cfg: CheckConfig = CheckConfig()) -> dict:
    """Per-clip results and the aggregate over ``clips``."""
    per = [check_clip(c, cfg) for c in clips]
    margins = [r["xcom_margin_m"] for r in per if r["xcom_margin_m"] is not None]
    finals = [r["final_xcom_margin_m"] for r in per if r["final_xcom_margin_m"] is not None]
    onsets = [r["step_onset_after_push_s"] for r in per if r["step_onset_after_push_s"] is not None]
    pairs = [[r["impulse_Ns"], r["step_length_m"]] for r in per if r["impulse_Ns"] is not None]
    groups: dict[tuple, list] = {}
    for r in per:
        if r["impulse_Ns"] is not None:
            groups.setdefault((r["push_angle_deg"], r["wall"], r["duration_s"]), []).append(
                (r["impulse_Ns"], r["step_length_m"]))
    stepped = [p for p in pairs if p[1] > 0]
    corr = float(np.corrcoef(np.array(stepped).T)[0, 1]) if len(stepped) > 2 else None
    return {
        "clips": len(per),
        "angles": sorted({r["push_angle_deg"] for r in per if r["push_angle_deg"] is not None}),
        "forces_N": sorted({r["force_N"] for r in per if r["force_N"] is not None}),
        "durations_s": sorted({r["duration_s"] for r in per if r["duration_s"] is not None}),
        "max_foot_penetration_m": max((r["max_foot_penetration_m"] for r in per), default=0.0),
        "max_stance_foot_sliding_m": max((r["max_stance_foot_sliding_m"] for r in per), default=0.0),
        "joint_limit_violations": sum(r["joint_limit_violations"] for r in per),
        "step_length_vs_impulse": pairs,
        "step_length_monotonic_per_angle": all(_monotone(g) for g in groups.values()),  # per angle, wall, duration
        "step_length_impulse_correlation": corr,
        "xcom_margin_m": min(margins) if margins else None,
        "final_xcom_margin_m": min(finals) if finals else None,
        "clips_with_recovery_steps": sum(r["recovery_steps"] > 0 for r in per),
        "clips_with_crossover_steps": sum(r["crossover_steps"] > 0 for r in per),
        "clips_with_turns": sum(abs(r["turn_deg"]) > 5.0 for r in per),
        "max_recovery_steps": max((r["recovery_steps"] for r in per), default=0),
        "min_step_onset_after_push_s": min(onsets) if onsets else None,
        "any_nan": any(r["any_nan"] for r in per),
        "max_com_plan_deviation_m": max((r["max_com_plan_deviation_m"] for r in per
                                         if r["max_com_plan_deviation_m"] is not None), default=None),
        "per_clip": per,
    }


def check_directory(directory: str | os.PathLike, cfg: CheckConfig = CheckConfig()) -> dict:
    paths = sorted(Path(directory).glob("*.npz"))
    if not paths:
        raise ValueError(f"{directory}: no .npz clips to check")
    return check_clips([load_clip(p) for p in paths], cfg)
