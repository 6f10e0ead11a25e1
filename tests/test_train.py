import dataclasses
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from pushstep.learn.train import train_pretrain
from pushstep.learn.train_config import config_to_toml, load_config, saved_config

torch.set_num_threads(1)
SMOKE = Path(__file__).resolve().parents[1] / "configs" / "pretrain-smoke.toml"


def smoke(samples: int = 3 * 8 * 32):
    # synthetic references (an empty motions folder): independent of the packaged dataset being rebuilt
    return replace(load_config(SMOKE), total_samples=samples, probe_every_iters=2, motions_dir="/nonexistent")


def test_config_round_trips_through_toml(tmp_path):
    cfg = load_config(SMOKE)
    path = tmp_path / "c.toml"
    path.write_text(config_to_toml(cfg))
    assert load_config(path) == cfg
    path.write_text("bogus_key = 1\n")
    with pytest.raises(ValueError, match="unknown keys"):
        load_config(path)


@pytest.mark.parametrize("overlap,iterations", [(True, 3), (False, 2)])
def test_resume_after_stop_equals_uninterrupted_run(tmp_path, capsys, overlap, iterations):
    cfg = replace(smoke(iterations * 8 * 32), overlap_update=overlap)
    full = train_pretrain(cfg, tmp_path / "full", progress=False)
    part = train_pretrain(cfg, tmp_path / "part", stop_after_iterations=iterations - 1, progress=False)
    assert part["iterations"] == iterations - 1
    with pytest.raises(ValueError, match="--resume"):
        train_pretrain(cfg, tmp_path / "part", progress=False)
    resumed = train_pretrain(cfg, tmp_path / "part", resume=True, progress=False)
    assert "resuming from" in capsys.readouterr().out
    assert resumed["samples"] == full["samples"] == cfg.total_samples
    a = torch.load(tmp_path / "full" / "policy.pt", weights_only=False)["actor"]
    b = torch.load(tmp_path / "part" / "policy.pt", weights_only=False)["actor"]
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0)
    assert (tmp_path / "part" / "config.toml").is_file() and any((tmp_path / "part" / "tb").iterdir())
    assert [h["samples"] for h in resumed["history"]] == [h["samples"] for h in full["history"]]


def test_resume_may_switch_the_input_layer_precision_but_nothing_else(tmp_path, capsys):
    exact = replace(smoke(2 * 8 * 32), actor=replace(smoke().actor, bf16_input_layer=False),
                    critic=replace(smoke().critic, bf16_input_layer=False))
    train_pretrain(exact, tmp_path / "run", stop_after_iterations=1, progress=False)
    fast = replace(exact, actor=replace(exact.actor, bf16_input_layer=True),
                   critic=replace(exact.critic, bf16_input_layer=True))
    with pytest.raises(ValueError, match="config differs"):
        train_pretrain(replace(fast, ppo=replace(fast.ppo, epochs=fast.ppo.epochs + 1)), tmp_path / "run",
                       resume=True, progress=False)
    resumed = train_pretrain(fast, tmp_path / "run", resume=True, progress=False)
    assert resumed["samples"] == fast.total_samples
    assert torch.load(tmp_path / "run" / "policy.pt", weights_only=False)["actor_config"]["bf16_input_layer"]


def test_killed_process_resumes_from_its_checkpoint(tmp_path, capsys):
    out = tmp_path / "run"
    cfg_path = tmp_path / "slow.toml"
    cfg_path.write_text(config_to_toml(replace(load_config(SMOKE), total_samples=10**9)))
    cmd = [sys.executable, "-m", "pushstep.learn.train", "--config", str(cfg_path), "--out", str(out)]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env)
    try:
        deadline = time.monotonic() + 60  # start-up and the first iteration: seconds, more on a loaded machine
        while not (out / "checkpoint.pt").exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert (out / "checkpoint.pt").exists()
        time.sleep(0.3)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    saved = torch.load(out / "checkpoint.pt", weights_only=False)["samples"]
    assert saved > 0
    result = train_pretrain(replace(load_config(cfg_path), total_samples=saved + 8 * 32), out, resume=True,
                            progress=False)
    assert f"resuming from {out / 'checkpoint.pt'}" in capsys.readouterr().out
    assert result["samples"] == saved + 8 * 32
    assert torch.load(out / "checkpoint.pt", weights_only=False)["samples"] == saved + 8 * 32


def test_shipped_config_is_the_documented_default():
    assert load_config(SMOKE.parent / "pretrain.toml") == load_config(None)


@pytest.mark.parametrize("path", sorted(SMOKE.parent.glob("pretrain*.toml")), ids=lambda p: p.name)
def test_every_committed_training_config_still_loads(path):
    # a renamed or removed key would otherwise surface only when someone resumes a branch from its header
    cfg = load_config(path)
    assert cfg.total_samples > 0 and cfg.env.n_envs > 0


def test_init_from_continues_counters_and_records_lineage(tmp_path, capsys):
    first = smoke(2 * 8 * 32)
    a = train_pretrain(first, tmp_path / "a", progress=False)
    second = replace(first, total_samples=a["samples"] + 8 * 32, env=replace(first.env, reference_start_probability=0.0))
    b = train_pretrain(second, tmp_path / "b", progress=False, init_from=tmp_path / "a" / "checkpoint.pt")
    assert "initialised from" in capsys.readouterr().out
    assert b["samples"] == a["samples"] + 8 * 32 and b["wall_s"] > a["wall_s"]
    assert [h["samples"] for h in b["history"]][: len(a["history"])] == [h["samples"] for h in a["history"]]
    policy = torch.load(tmp_path / "b" / "policy.pt", weights_only=False)
    assert policy["lineage"][0]["samples"] == a["samples"]
    wider = replace(second, actor=replace(second.actor, hidden=(32, 32)))
    with pytest.raises(ValueError, match="network shapes"):
        train_pretrain(wider, tmp_path / "c", progress=False, init_from=tmp_path / "a" / "checkpoint.pt")


@pytest.mark.parametrize("source,target,added,name", [
    ({"observe_heading": False}, {"observe_heading": True}, 2, "heading"),
    ({}, {"observe_lead_leg": True}, 1, "preferred leg")])
def test_init_from_a_run_without_an_observed_feature_widens_its_networks(tmp_path, capsys, source, target, added, name):
    first = replace(smoke(8 * 32), env=replace(smoke().env, **source))
    a = train_pretrain(first, tmp_path / "a", progress=False)
    second = replace(first, total_samples=a["samples"] + 8 * 32, env=replace(first.env, **target))
    train_pretrain(second, tmp_path / "b", progress=False, init_from=tmp_path / "a" / "checkpoint.pt")
    assert f"did not observe the {name}; its actor and critic get {added} zero-weight inputs" in capsys.readouterr().out
    old = torch.load(tmp_path / "a" / "policy.pt", weights_only=False)
    new = torch.load(tmp_path / "b" / "policy.pt", weights_only=False)
    assert new["obs_dim"] == old["obs_dim"] + added
    assert all(new["env_config"][key] for key in target)


def test_init_from_a_run_without_turn_features_widens_its_discriminator(tmp_path, capsys):
    plain = smoke(8 * 32)
    a = train_pretrain(plain, tmp_path / "a", progress=False)
    turned = replace(plain, total_samples=a["samples"] + 8 * 32, env=replace(plain.env, disc_heading=True))
    train_pretrain(turned, tmp_path / "b", progress=False, init_from=tmp_path / "a" / "checkpoint.pt")
    assert "no turn features" in capsys.readouterr().out
    old = torch.load(tmp_path / "a" / "checkpoint.pt", weights_only=False)["disc"]["hidden.0.weight"]
    new = torch.load(tmp_path / "b" / "checkpoint.pt", weights_only=False)["disc"]["hidden.0.weight"]
    assert new.shape == (old.shape[0], old.shape[1] + 5 * 2)
    norm = torch.load(tmp_path / "b" / "checkpoint.pt", weights_only=False)["disc"]["input_norm.var"].reshape(5, -1)
    assert torch.all(norm[:, -2:] < 0.5)  # the sway clips hardly turn: not the identity's unit variance


def test_init_from_a_run_without_the_disc_leg_widens_its_discriminator(tmp_path, capsys):
    legged = replace(smoke(8 * 32), env=replace(smoke().env, observe_lead_leg=True))
    a = train_pretrain(legged, tmp_path / "a", progress=False)
    judged = replace(legged, total_samples=a["samples"] + 8 * 32, env=replace(legged.env, disc_lead_leg=True))
    train_pretrain(judged, tmp_path / "b", progress=False, init_from=tmp_path / "a" / "checkpoint.pt")
    assert "had no preferred leg" in capsys.readouterr().out
    old = torch.load(tmp_path / "a" / "checkpoint.pt", weights_only=False)["disc"]
    new = torch.load(tmp_path / "b" / "checkpoint.pt", weights_only=False)["disc"]
    assert new["hidden.0.weight"].shape == (old["hidden.0.weight"].shape[0], old["hidden.0.weight"].shape[1] + 5)
    # the synthetic sway clips give either leg, and so do the agents: a +-1 feature with mean near 0
    mean, var = (new[f"input_norm.{k}"].reshape(5, -1)[:, -1] for k in ("mean", "var"))
    assert torch.all(mean.abs() < 0.3)
    torch.testing.assert_close(var, 1.0 - mean.square(), rtol=0.0, atol=1e-6)


def test_split_quality_columns_weigh_up_to_eq1():
    from pushstep.learn.rewards import total_reward
    from pushstep.learn.train import column_weights, reward_columns

    split = replace(smoke(), split_quality=True)
    assert reward_columns(split) == ("imitation", "balance", "foot", "heading", "effort")
    rng = np.random.default_rng(0)
    imit, balance, terms = rng.uniform(-1, 1, 6), rng.uniform(0, 1, 6), rng.uniform(0, 1, (6, 3))
    columns = np.column_stack([0.5 * (imit + 1), balance, terms])
    np.testing.assert_allclose(columns @ np.asarray(column_weights(split)),
                               total_reward(imit, balance, terms.mean(axis=1), split.reward_weights))
    assert column_weights(smoke()) == tuple(smoke().reward_weights)
    shares = (0.35, 0.5, 0.15)
    weighted = replace(split, env=replace(split.env, rewards=replace(split.env.rewards, quality_shares=shares)))
    np.testing.assert_allclose(columns @ np.asarray(column_weights(weighted)),
                               total_reward(imit, balance, terms @ np.asarray(shares), split.reward_weights))


def test_init_from_a_one_quality_head_run_splits_its_critic_head(tmp_path, capsys):
    plain = smoke(8 * 32)
    a = train_pretrain(plain, tmp_path / "a", progress=False)
    split = replace(plain, total_samples=a["samples"] + 8 * 32, split_quality=True)
    b = train_pretrain(split, tmp_path / "b", progress=False, init_from=tmp_path / "a" / "checkpoint.pt")
    assert "start as copies" in capsys.readouterr().out
    critic = torch.load(tmp_path / "b" / "checkpoint.pt", weights_only=False)["critic"]
    assert critic["value_head.weight"].shape[0] == 5
    assert b["samples"] == a["samples"] + 8 * 32
    from pushstep.learn.train import Trainer

    trainer = Trainer(split)
    try:
        trainer.load_state_dict(torch.load(tmp_path / "b" / "checkpoint.pt", weights_only=False))
        stats = trainer.iteration()
    finally:
        trainer.close()
    assert stats["reward/quality"] == pytest.approx(np.mean([stats["reward/foot"], stats["reward/heading"],
                                                             stats["reward/effort"]]))


def test_saved_config_keeps_the_behaviour_of_runs_older_than_a_key():
    values = dataclasses.asdict(load_config(None))
    assert values["env"]["action_smoothing"] > 0 and values["disc"]["instance_noise"] > 0  # today's defaults
    del values["env"]["action_smoothing"], values["disc"]["instance_noise"], values["env"]["rewards"]["heading_wide_share"]
    old = saved_config(values)
    assert old.env.action_smoothing == 0.0 and old.disc.instance_noise == 0.0
    assert old.env.rewards.heading_wide_share == 0.0
    assert saved_config(dataclasses.asdict(load_config(None))) == load_config(None)


def test_ship_makes_a_run_policy_loadable_with_config_and_curve(tmp_path):
    from pushstep.cli import main
    from pushstep.learn.policy import load_controller

    train_pretrain(smoke(2 * 8 * 32), tmp_path / "run", progress=False)
    assert main(["train", "ship", str(tmp_path / "run"), "--out", str(tmp_path / "policies")]) == 0
    shipped = tmp_path / "policies"
    assert (shipped / "pretrain.pt").read_bytes() == (tmp_path / "run" / "policy.pt").read_bytes()
    assert load_config(shipped / "pretrain.toml") == smoke(2 * 8 * 32)
    assert (shipped / "pretrain_curve.png").stat().st_size > 1000
    assert callable(load_controller(shipped / "pretrain.pt"))
    assert main(["train", "ship", str(tmp_path / "nothing"), "--out", str(shipped)]) == 2


def test_smoothness_weight_reaches_the_update_of_a_training_iteration():
    from pushstep.learn.train import Trainer

    base = smoke()
    trainer = Trainer(replace(base, ppo=replace(base.ppo, smoothness_weight=0.1)))
    stats = trainer.iteration()
    assert stats["ppo/smoothness_loss"] > 0
    assert "ppo/smoothness_loss" not in Trainer(base).iteration()


def test_the_still_stance_smoothness_draws_only_from_agents_standing_still():
    from pushstep.learn.train import Trainer

    base = smoke()
    trainer = Trainer(replace(base, ppo=replace(base.ppo, smoothness_weight=0.1, smoothness_still_speed=0.1)))
    ro = trainer._collect(trainer.actor)
    picked = trainer._smoothness_samples(ro).numpy()
    speed, both = ro.com_speed.reshape(-1), ro.double_support.reshape(-1)
    assert (speed[picked] < 0.1).all() and both[picked].all()
    everywhere = Trainer(replace(base, ppo=replace(base.ppo, smoothness_weight=0.1)))._smoothness_samples(ro).numpy()
    assert set(picked) <= set(everywhere) and len(picked) < len(everywhere)
    assert 0 < trainer.iteration()["ppo/smoothness_pool_fraction"] < 1


def test_reward_weight_warmup_moves_linearly_to_eq1_and_reaches_the_update():
    from pushstep.learn.train import Trainer

    base = smoke()
    per = base.samples_per_iter
    cfg = replace(base, reward_weights_warmup=(0.2, 0.6, 0.2), reward_weights_warmup_samples=4 * per)
    assert cfg.weights_at(0) == (0.2, 0.6, 0.2)
    np.testing.assert_allclose(cfg.weights_at(2 * per), (0.4, 0.4, 0.2))
    assert cfg.weights_at(4 * per) == tuple(cfg.reward_weights) == cfg.weights_at(10**9)
    assert base.weights_at(0) == tuple(base.reward_weights)  # no warm-up: Eq. 1's weights from the start
    trainer = Trainer(cfg)
    seen = [trainer.iteration()["reward/weight_imitation"] for _ in range(2)]
    np.testing.assert_allclose(seen, [0.2, 0.3], rtol=1e-6)
    np.testing.assert_allclose(trainer.ppo.reward_weights.numpy(), (0.3, 0.5, 0.2), rtol=1e-6)
    assert "reward/weight_imitation" not in Trainer(base).iteration()


@pytest.mark.parametrize("field,value", [("reward_weights_warmup", (0.2, 0.8)),
                                         ("reward_weights_warmup", (0.2, float("nan"), 0.2)),
                                         ("reward_weights_warmup_samples", -1)])
def test_bad_reward_weight_warmup_is_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        replace(smoke(), **{field: value})


def test_first_step_cloning_needs_the_hindsight_leg():
    from pushstep.learn.nets import Actor, ActorConfig, CriticConfig, MultiCritic
    from pushstep.learn.ppo import PPOConfig, PPOUpdater

    cfg = smoke()
    with pytest.raises(ValueError, match="first_step_bc_weight"):
        replace(cfg, ppo=replace(cfg.ppo, first_step_bc_weight=1.0))
    env = replace(cfg.env, observe_lead_leg=True, lead_leg_hindsight=True)
    assert replace(cfg, env=env, ppo=replace(cfg.ppo, first_step_bc_weight=1.0)).ppo.first_step_bc_weight == 1.0
    with pytest.raises(ValueError, match="first_step_bc_weight"):
        PPOUpdater(Actor(2, 1, ActorConfig(hidden=(4,))), MultiCritic(2, 1, CriticConfig(hidden=(4,))), [1.0],
                   PPOConfig(first_step_bc_weight=-1.0))


def test_the_imitation_gate_takes_the_pay_from_stances_the_capture_point_has_left():
    from pushstep.learn.train import Trainer

    base = smoke()
    gated = replace(base, env=replace(base.env, rewards=replace(base.env.rewards, imitation_gate_cap=-1.0,
                                                                imitation_gate_margin_m=0.1)))
    trainer = Trainer(gated)
    ro = trainer._collect(trainer.actor)
    assert ro.stance_gap_m.shape == ro.fell.shape and np.all(ro.stance_gap_m >= 0)
    # every step standing 0.2 m short of capture: r_imit capped at -1 everywhere, (r + 1) / 2 = 0
    stats = trainer._learn(replace(ro, stance_gap_m=np.full_like(ro.stance_gap_m, 0.2)))
    assert stats["reward/imitation"] == 0.0 and stats["episode/stance_out_fraction"] == 1.0
    # within the margin nothing is capped
    assert trainer._learn(replace(ro, stance_gap_m=np.full_like(ro.stance_gap_m, 0.1)))["reward/imitation"] > 0.0


def test_probe_scalars_pool_the_straight_pushes_as_the_symmetric_start():
    from pushstep.learn.train import probe_scalars

    angles = np.array([0.0, 90.0, 180.0, 270.0, 360.0, 90.0])
    forces = np.array([100.0, 100.0, 100.0, 200.0, 200.0, 200.0])
    success = np.array([1.0, 1.0, 0.0, 0.0, 0.0, 1.0])
    out = probe_scalars(angles, forces, success, np.zeros(6), np.ones(6), (100.0, 200.0))
    assert out["probe/symmetric_start_success"] == pytest.approx(1.0 / 3.0)   # 0, 180 and 360 deg
    assert out["probe/success_100N"] == pytest.approx(2.0 / 3.0)
    assert out["probe/success_200N"] == pytest.approx(1.0 / 3.0)
    assert out["probe/success_rate"] == pytest.approx(0.5) and out["probe/foot_sliding_cm"] == 1.0
    assert "probe/symmetric_start_success" not in probe_scalars(angles[[1, 3]], forces[[1, 3]], success[[1, 3]],
                                                                 np.zeros(2), np.ones(2), (100.0, 200.0))
