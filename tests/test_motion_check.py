"""The dataset check on the shipped dataset, and that it notices broken clips."""
from __future__ import annotations

import numpy as np
import pytest

from pushstep.motion.check import check_clip, check_clips
from pushstep.motion.clip import stance_clip
from pushstep.motion.synth import clip_paths, load_dataset, shipped_dataset_dir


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
    assert report["max_foot_penetration_m"] <= 0.01
    assert report["max_stance_foot_sliding_m"] <= 0.01
    assert report["joint_limit_violations"] == 0
    assert report["step_length_monotonic_per_angle"] and report["step_length_impulse_correlation"] > 0.5
    assert report["xcom_margin_m"] > 0
    assert report["min_step_onset_after_push_s"] >= 0.3 - 1e-9
    assert 1 <= report["max_recovery_steps"] <= 2
    # Small pushes are absorbed in place, large ones need a step.
    per = {(r["push_angle_deg"], r["force_N"], r["wall"]): r for r in report["per_clip"]}
    assert per[(0.0, 70.0, False)]["recovery_steps"] == 0
    assert all(per[(a, 200.0, w)]["recovery_steps"] >= 1 for a in (0.0, 90.0, 180.0, 270.0) for w in (False, True))


def test_check_sees_sinking_and_sliding_feet():
    clip = stance_clip(30)
    sunk = clip.root_pos.copy()
    sunk[10:, 2] -= 0.03
    sunk[10:, 0] += np.linspace(0, 0.05, 20)
    bad = type(clip)(fps=clip.fps, root_pos=sunk, root_quat=clip.root_quat, joint_angles=clip.joint_angles)
    r = check_clip(bad)
    assert r["max_foot_penetration_m"] == pytest.approx(0.03, abs=1e-6)
    assert r["max_stance_foot_sliding_m"] == pytest.approx(0.05, abs=1e-6)
    angles = clip.joint_angles.copy()
    angles[3, 0] = np.deg2rad(90)  # lumbar flexion beyond its 60 degree limit
    r = check_clip(type(clip)(fps=clip.fps, root_pos=clip.root_pos, root_quat=clip.root_quat, joint_angles=angles))
    assert r["joint_limit_violations"] == 1
