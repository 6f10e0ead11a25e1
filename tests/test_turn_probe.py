"""The turning probe: clips turned rigidly at a constant yaw rate, scored by a run's discriminator."""
from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from pushstep.learn.features import qpos_link_poses
from pushstep.learn.train import train_pretrain
from pushstep.learn.train_config import load_config
from pushstep.learn.turn_probe import turn_clip, turning_scores
from pushstep.motion.synth import clip_paths, load_dataset

torch.set_num_threads(1)
SMOKE = Path(__file__).resolve().parents[1] / "configs" / "pretrain-smoke.toml"


def _yaw(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = quat.T
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def test_a_turned_clip_is_the_same_motion_turning_at_the_rate():
    clip = load_dataset()[0]
    turned = turn_clip(clip.qpos, clip.fps, 60.0)
    np.testing.assert_allclose(turn_clip(clip.qpos, clip.fps, 0.0), clip.qpos, atol=1e-12)
    np.testing.assert_array_equal(turned[:, 7:], clip.qpos[:, 7:])
    t = np.arange(clip.n_frames) / clip.fps
    change = np.unwrap(_yaw(turned[:, 3:7]) - _yaw(clip.qpos[:, 3:7]))
    np.testing.assert_allclose(change, np.radians(60.0) * t, atol=1e-9)
    # Rigid per frame: distances between links and heights are unchanged.
    before, _ = qpos_link_poses(clip.qpos[::20])
    after, _ = qpos_link_poses(turned[::20])
    dist = lambda p: np.linalg.norm(p[:, :, None] - p[:, None, :], axis=-1)
    np.testing.assert_allclose(dist(after), dist(before), atol=1e-9)
    np.testing.assert_allclose(after[..., 2], before[..., 2], atol=1e-9)


def test_turning_scores_of_a_smoke_run(tmp_path):
    run = tmp_path / "run"
    train_pretrain(replace(load_config(SMOKE), total_samples=8 * 32, probe_every_iters=10**6), run, progress=False)
    motions = tmp_path / "motions"
    motions.mkdir()
    for path in clip_paths()[:2]:
        shutil.copy(path, motions)
    result = turning_scores(run / "checkpoint.pt", motions, [0.0, 60.0])
    assert result["clips"] == 2 and [r["yaw_rate_deg_s"] for r in result["rates"]] == [0.0, 60.0]
    for row in result["rates"]:
        assert -1.0 <= row["r_imit_mean"] <= 1.0 and 0.0 <= row["share_at_minus_1"] <= 1.0
    with pytest.raises(ValueError, match="yaw_rates"):
        turning_scores(run / "checkpoint.pt", motions, [float("nan")])
    with pytest.raises(ValueError, match="checkpoint"):
        turning_scores(run / "policy.pt", motions, [0.0])
