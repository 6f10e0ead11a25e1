import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from pushstep.experiments.pretrain_eval import evaluate, load_policy, quiet_stance, symmetric_start
from pushstep.learn.train import train_pretrain
from pushstep.learn.train_config import load_config

torch.set_num_threads(1)
SMOKE = Path(__file__).resolve().parents[1] / "configs" / "pretrain-smoke.toml"


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    cfg = replace(load_config(SMOKE), total_samples=8 * 32, probe_every_iters=10**6)
    train_pretrain(cfg, out, progress=False)
    return out / "policy.pt"


def test_evaluate_keys_and_ranges(policy):
    result = evaluate(policy, seed=1, angles=[0.0, 180.0], forces=[30.0, 400.0], durations=[1.0], torch_threads=1)
    for key in ("trials", "success_rate", "success_rate_le_200N", "heading_dev_deg", "foot_sliding_cm",
                "kinetic_energy_J", "max_push_N", "max_push_N_by_angle", "samples_trained", "train_wall_h",
                "stance_foot_sliding_cm", "stance_action_rate_rad", "stance_action_rate_worst_joint"):
        assert key in result
    assert result["trials"] == 4
    assert 0.0 <= result["success_rate"] <= 1.0
    assert result["success_by_force"]["400"] == 0.0  # 400 N for 1 s fells any policy of this budget
    assert set(result["max_push_N_by_angle"]) == {"0", "180"}
    assert 0.0 <= result["max_push_N"] < 400.0
    assert result["samples_trained"] == 8 * 32
    recovered = result["success_rate"] > 0
    assert (result["heading_dev_deg_recovered"] is not None) == recovered
    assert (result["foot_sliding_cm_recovered"] is not None) == recovered
    assert result["heading_dev_deg_recovered_by_force"]["400"] is None  # nobody recovered from 400 N
    assert result["foot_sliding_cm_recovered_by_force"]["400"] is None
    assert result["heading_peak_deg_recovered_by_force"]["400"] is None
    if result["success_by_force"]["30"] > 0:
        assert result["foot_sliding_cm_recovered_by_force"]["30"] >= 0.0
        # the end of a trial is one of the steps the peak is taken over
        assert result["heading_peak_deg_recovered_by_force"]["30"] >= result["heading_dev_deg_recovered_by_force"]["30"]
    by_angle = result["heading_dev_deg_by_angle"]
    assert set(by_angle) == set(result["success_by_angle"]) == {"0", "180"}
    assert np.isclose(np.mean(list(by_angle.values())), result["heading_dev_deg"])  # 2 trials per angle
    assert np.isclose(np.mean(list(result["success_by_angle"].values())), result["success_rate"])
    crossings = result["crossover_steps_by_force"]
    assert set(crossings) == {"30", "400"} and all(0 <= v <= result["foot_lift_offs_by_force"][k] for k, v in crossings.items())
    assert set(result["capture_out_cm_by_force"]) == set(result["first_lift_off_s_by_force"]) == {"30", "400"}
    assert all(np.isfinite(v) and v >= 0.0 for v in result["capture_out_cm_by_force"].values())
    assert all(v is None or v > 0 for v in result["first_lift_off_s_by_force"].values())  # after the onset
    assert set(result["first_step_s_by_force"]) == set(result["capture_out_step_cm_by_force"]) == {"30", "400"}
    assert set(result["first_step_s_by_angle"]) == {"0", "180"}
    assert all(v is None or v > 0 for v in result["first_step_s_by_force"].values())
    json.dumps(result)


def test_skipping_the_bisection_leaves_the_grid_measures_unchanged(policy, tmp_path):
    from pushstep.cli import main

    grid = dict(seed=2, angles=[90.0], forces=[50.0, 120.0], durations=[1.0], torch_threads=1)
    full, quick = evaluate(policy, **grid), evaluate(policy, bisection=False, **grid)
    assert quick["max_push_N"] is None and quick["max_push_N_by_angle"] is None
    for key in ("success_rate", "success_by_force", "heading_dev_deg", "foot_sliding_cm", "kinetic_energy_J"):
        assert quick[key] == full[key]
    out = tmp_path / "quick.json"
    assert main(["eval", "pretrain", "--policy", str(policy), "--seed", "2", "--angles", "90", "--forces", "50",
                 "--json", str(out), "--no-max-push"]) == 0
    assert json.loads(out.read_text())["max_push_N"] is None


def test_evaluate_rejects_bad_input(policy, tmp_path):
    with pytest.raises(ValueError):
        evaluate(policy, angles=[], forces=[10.0], durations=[1.0])
    with pytest.raises(ValueError):
        evaluate(tmp_path / "missing.pt")


def test_quiet_stance_measures_the_change_of_the_actions_and_the_sliding(policy):
    _, env_config, _ = load_policy(policy)
    still = quiet_stance(lambda obs: np.zeros((len(obs), 33)), env_config, seed=3, seconds=2.0)
    assert still["stance_action_rate_rad"] == 0.0
    assert still["stance_fell"] == 0  # the PD-held neutral stance stands
    assert 0.0 <= still["stance_foot_sliding_cm"] < 5.0
    calls = {"n": 0}

    def knee_buzz(obs):  # the left knee's target flips by 0.1 rad every control step
        calls["n"] += 1
        actions = np.zeros((len(obs), 33))
        actions[:, 24] = 0.05 if calls["n"] % 2 else -0.05
        return actions

    buzz = quiet_stance(knee_buzz, env_config, seed=3, seconds=2.0)
    assert buzz["stance_action_rate_worst_joint"] == "left_knee_flex"
    assert np.isclose(buzz["stance_action_rate_worst_rad"], 0.1)
    assert np.isclose(buzz["stance_action_rate_rad"], 0.1 / 33)


def test_symmetric_start_is_left_right_symmetric_and_a_held_stance_falls_there(policy):
    from pushstep.learn.mirror import observation_mirror
    from pushstep.learn.envs import OBS_FRAMES
    from pushstep.learn.observations import LEAD_LEG_FEATURES

    _, env_config, _ = load_policy(policy)
    mirror = observation_mirror(OBS_FRAMES, env_config.observe_heading, env_config.observe_lead_leg)
    first = []

    def held(obs):  # the PD servos hold the neutral pose
        if not first:
            first.append(obs.copy())
        return np.zeros((len(obs), 33))

    result = symmetric_start(held, env_config, seed=3, forces=(200.0,))
    body = slice(0, first[0].shape[1] - (LEAD_LEG_FEATURES if env_config.observe_lead_leg else 0))
    # the start is its own mirror image (the preferred-leg input aside, which is the policy's tie-breaker)
    np.testing.assert_allclose(mirror(first[0])[:, body], first[0][:, body], atol=1e-5)
    # 200 N for 1 s (200 N s) topples a body that does not step, straight behind and straight in front
    assert result["symmetric_start_success_by_angle"] == {"0": 0.0, "180": 0.0}
    assert result["symmetric_start_success"] == 0.0
