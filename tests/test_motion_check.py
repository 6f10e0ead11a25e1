"""The dataset check on the shipped dataset, and that it notices broken clips."""
from __future__ import annotations

import numpy as np
import pytest

from pushstep.motion.check import check_clip, check_clips
from pushstep.motion.clip import stance_clip
from pushstep.motion.lipm import BalanceConfig
from pushstep.motion.synth import SynthConfig, clip_paths, load_dataset, quality_faults, shipped_dataset_dir


@pytest.fixture(scope="module")
def report():
    return check_clips(load_dataset())


def test_shipped_dataset_covers_the_grid(report):
    assert report["clips"] >= 64 and len(list(shipped_dataset_dir().glob("*.npz"))) == report["clips"]
    assert report["angles"] == [0, 45, 90, 135, 180, 225, 270, 315]
    assert len(report["forces_N"]) >= 4 and min(report["forces_N"]) >= 70 and max(report["forces_N"]) <= 200
    walls = {r["wall"] for r in report["per_clip"]}
    assert walls == {True, False}
    assert sum(p.stat().st_size for p in clip_paths()) < 5e6


def test_shipped_dataset_is_physically_plausible(report):
    gates = SynthConfig()
    assert report["max_foot_penetration_m"] <= gates.max_foot_penetration_m
    assert report["max_stance_foot_sliding_m"] <= gates.max_stance_sliding_m
    assert report["max_com_plan_deviation_m"] <= gates.max_com_plan_deviation_m
    shoves = [r for r in report["per_clip"] if r["duration_s"] == 0.2]
    assert max(r["max_stance_foot_sliding_m"] for r in shoves) <= 0.003
    assert report["joint_limit_violations"] == 0
    assert report["step_length_monotonic_per_angle"] and report["step_length_impulse_correlation"] > 0.5
    # Every recovery lands its last step beyond the extrapolated CoM; a one-step recovery from a shove lands
    # its only step there. The early steps of a held push may land short of it (another step follows).
    assert report["final_xcom_margin_m"] > 0
    shove_margins = [r["xcom_margin_m"] for r in report["per_clip"]
                     if r["duration_s"] == 0.2 and r["xcom_margin_m"] is not None]
    assert min(shove_margins) > 0
    assert report["min_step_onset_after_push_s"] >= 0.3 - 1e-9
    assert 1 <= report["max_recovery_steps"] <= BalanceConfig().max_recovery_steps
    # Small shoves are absorbed in place, large ones need a step.
    per = {(r["push_angle_deg"], r["force_N"], r["wall"]): r for r in report["per_clip"] if r["duration_s"] == 0.2}
    assert per[(0.0, 70.0, False)]["recovery_steps"] == 0
    assert all(per[(a, 200.0, w)]["recovery_steps"] >= 1 for a in (0.0, 90.0, 180.0, 270.0) for w in (False, True))


def test_shipped_dataset_has_sustained_pushes(report):
    assert report["durations_s"] == [0.2, 1.0]
    sustained = [r for r in report["per_clip"] if r["duration_s"] == 1.0]
    assert len(sustained) >= 16
    # 70 N held for 1 s (70 N s) needs a step in most directions (not along the diagonals, where the base of
    # support is longest); as a 0.2 s shove (14 N s) it needs none
    held = [r for r in sustained if r["force_N"] == 70.0]
    shoves = [r for r in report["per_clip"] if r["duration_s"] == 0.2 and r["force_N"] == 70.0]
    assert len(held) == 16 and sum(r["recovery_steps"] >= 1 for r in held) >= 12
    assert all(r["recovery_steps"] == 0 for r in shoves)
    # Held sideways pushes of 150 N are caught with crossover steps; sagittal pushes never cross the feet.
    strong = [r for r in sustained if r["force_N"] == 150.0]
    assert len(strong) >= 6
    side = [r for r in strong if r["push_angle_deg"] in (90.0, 270.0)]
    assert side and all(r["crossover_steps"] >= 1 for r in side)
    assert all(r["crossover_steps"] == 0 for r in report["per_clip"] if r["push_angle_deg"] in (0.0, 180.0))


def test_check_sees_sinking_and_sliding_feet():
    clip = stance_clip(30)
    sunk = clip.root_pos.copy()
    sunk[10:, 2] -= 0.03
    sunk[10:, 0] += np.linspace(0, 0.05, 20)
    bad = type(clip)(fps=clip.fps, root_pos=sunk, root_quat=clip.root_quat, joint_angles=clip.joint_angles)
    r = check_clip(bad)
    assert r["max_foot_penetration_m"] == pytest.approx(0.03, abs=1e-6)
    assert r["max_stance_foot_sliding_m"] == pytest.approx(0.05, abs=1e-6)
    faults = quality_faults(bad)
    assert len(faults) == 2 and faults[0].startswith("stance sliding") and faults[1].startswith("penetration")
    assert quality_faults(clip) == []
    angles = clip.joint_angles.copy()
    angles[3, 0] = np.deg2rad(90)  # lumbar flexion beyond its 60 degree limit
    r = check_clip(type(clip)(fps=clip.fps, root_pos=clip.root_pos, root_quat=clip.root_quat, joint_angles=angles))
    assert r["joint_limit_violations"] == 1
