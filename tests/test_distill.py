from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from pushstep.learn.distill import (DistillConfig, Distiller, MirrorTeacher, distill, load_distill_config,
                                    mirrored_pushes)
from pushstep.learn.mirror import action_mirror, observation_mirror
from pushstep.learn.nets import Actor, ActorConfig

torch.set_num_threads(1)
SMOKE = Path(__file__).resolve().parents[1] / "configs" / "pretrain-smoke.toml"
TINY = dict(total_samples=4 * 8 * 8, steps_per_iter=8, teacher_rollout_samples=64, buffer_samples=1024, min_buffer_samples=64,
            minibatch_size=64, updates_per_iter=2, probe_every_iters=1000, checkpoint_minutes=1e-9)


@pytest.fixture(scope="module")
def teacher(tmp_path_factory) -> Path:
    """A smoke-trained policy (8 agents; synthetic references)."""
    from pushstep.learn.train import train_pretrain
    from pushstep.learn.train_config import load_config

    # synthetic references (no motions folder), as tests/test_train.py's smoke runs
    config = replace(load_config(SMOKE), total_samples=8 * 32, probe_every_iters=1, motions_dir="/nonexistent")
    run = tmp_path_factory.mktemp("teacher")
    train_pretrain(config, run, progress=False)
    return run / "policy.pt"


def test_mirrored_pushes_take_the_half_of_the_body_as_it_stood_at_the_start():
    angles = np.array([90.0, 270.0, 0.0, 180.0, 300.0, 300.0])
    start = np.array([0.0, 0.0, 0.0, 0.0, 0.0, np.deg2rad(200.0)])  # the last body faced 200 deg: 300 is on its left
    started = np.ones(6, dtype=bool)
    right = mirrored_pushes(angles, start, started, "right")
    np.testing.assert_array_equal(right, [False, True, False, False, True, False])
    np.testing.assert_array_equal(mirrored_pushes(angles, start, started, "left"), [True, False, False, False, False, True])
    assert not mirrored_pushes(angles, start, np.zeros(6, dtype=bool), "right").any()  # no push yet: no side
    near = np.array([190.0, 200.0, 215.0, 270.0, 325.0, 335.0])  # sideways shares 0.17, 0.34, 0.57, 1, 0.57, 0.42
    np.testing.assert_array_equal(mirrored_pushes(near, np.zeros(6), started, "right", 0.5),
                                  [False, False, True, True, True, False])


def test_the_teacher_answers_the_mirrored_state_with_the_mirror_of_its_answer():
    torch.manual_seed(0)
    actor = Actor(observation_mirror(4, True).index.size, action_mirror().index.size, ActorConfig(hidden=(32,)))
    with torch.no_grad():
        for p in actor.parameters():
            p.normal_(0, 0.3)
    om, am = observation_mirror(4, True), action_mirror()
    teacher = MirrorTeacher(actor, om, am)
    obs = np.random.default_rng(1).normal(size=(5, om.index.size)).astype(np.float32)
    plain = teacher(obs, np.zeros(5, dtype=bool))
    mirrored = teacher(om(obs), np.ones(5, dtype=bool))
    np.testing.assert_allclose(mirrored, am(plain), atol=1e-6)
    mixed = teacher(obs, np.array([True, False, True, False, False]))
    np.testing.assert_allclose(mixed[1], plain[1], atol=1e-6)
    assert np.abs(mixed[0] - plain[0]).max() > 1e-3  # a random actor is not symmetric: the mirror changes it


def test_regression_moves_the_student_onto_the_teachers_labels(teacher):
    run = Distiller(DistillConfig(**{**TINY, "updates_per_iter": 1, "lr": 1e-3}), teacher)
    try:
        for _ in range(3):
            run.iteration()
        obs = torch.from_numpy(run.buffer_obs[:run.buffer_size])
        labels = torch.from_numpy(run.buffer_labels[:run.buffer_size])
        from pushstep.learn.distill import distill_loss
        before = distill_loss(run.student, obs, labels).item()
        for _ in range(30):
            run._regress()
        after = distill_loss(run.student, obs, labels).item()
    finally:
        run.close()
    assert before > 0 and after < 0.5 * before


def test_a_stopped_distillation_resumes_and_ships(tmp_path, capsys, teacher):
    from pushstep.cli import main
    from pushstep.experiments.pretrain_eval import load_policy

    cfg = DistillConfig(**TINY)
    first = distill(cfg, teacher, tmp_path / "run", stop_after_iterations=1, progress=False)
    assert first["samples"] == 8 * 8
    with pytest.raises(ValueError, match="--resume"):
        distill(cfg, teacher, tmp_path / "run", progress=False)
    with pytest.raises(ValueError, match="beyond"):
        distill(replace(cfg, mirrored_half="left"), teacher, tmp_path / "run", resume=True, progress=False)
    done = distill(replace(cfg, lr=2e-4), teacher, tmp_path / "run", resume=True, progress=False)
    assert "resuming from" in capsys.readouterr().out
    assert done["samples"] == cfg.total_samples
    assert load_distill_config(tmp_path / "run" / "distill.toml") == replace(cfg, lr=2e-4)
    actor, _, payload = load_policy(tmp_path / "run" / "policy.pt")
    source = torch.load(teacher, weights_only=False)
    assert payload["samples"] == source["samples"] + cfg.total_samples
    assert payload["wall_s"] > source["wall_s"]
    assert payload["lineage"][-1]["role"] == "distillation teacher"
    assert main(["train", "ship", str(tmp_path / "run"), "--out", str(tmp_path / "policies")]) == 0
    assert (tmp_path / "policies" / "pretrain_curve.png").is_file()
    assert load_distill_config(tmp_path / "policies" / "pretrain_distill.toml") == replace(cfg, lr=2e-4)


def test_bad_distill_input_is_one_line_and_exit_2(tmp_path, teacher):
    from pushstep.cli import main

    assert main(["train", "distill", "--teacher", str(tmp_path / "none.pt"), "--out", str(tmp_path / "r")]) == 2
    bad = tmp_path / "bad.toml"
    bad.write_text("mirrored_half = 'up'\n")
    assert main(["train", "distill", "--teacher", str(teacher), "--config", str(bad), "--out", str(tmp_path / "r")]) == 2
    bad.write_text("no_such_key = 1\n")
    with pytest.raises(ValueError, match="unknown keys"):
        load_distill_config(bad)


def test_a_distilled_actor_joins_a_checkpoints_critic_with_honest_counters(tmp_path, teacher):
    from pushstep.learn.checkpoint import load_checkpoint
    from pushstep.learn.train import Trainer
    from pushstep.learn.train_config import saved_config

    cfg = DistillConfig(**{**TINY, "total_samples": 2 * 8 * 8})
    distill(cfg, teacher, tmp_path / "run", progress=False)
    student = load_checkpoint(tmp_path / "run" / "policy.pt")
    state = load_checkpoint(teacher.with_name("checkpoint.pt"))
    trainer = Trainer(saved_config(state["config"]))
    try:
        trainer.init_from(state, "teacher")
        trainer.ppo._set_actor_lr(3e-6)  # as if KL-adapted
        trainer.take_actor_from(student, "student")
        for key, value in student["actor"].items():
            torch.testing.assert_close(trainer.actor.state_dict()[key], value, rtol=0, atol=0)
        assert trainer.samples == state["samples"] + cfg.total_samples  # the teacher's samples are counted once
        assert trainer.lineage[-1]["role"] == "actor taken from"
        assert not trainer.ppo.actor_optimizer.state  # a fresh optimiser: the moments were the old actor's
        assert trainer.ppo.actor_lr == pytest.approx(3e-6)  # but the adapted lr, not the config's start
        with pytest.raises(ValueError, match="--actor-from"):
            trainer.take_actor_from({**student, "obs_dim": 3}, "bad")
    finally:
        trainer.close()


def test_a_snapshot_of_the_checkpoints_own_run_adds_no_samples(tmp_path, teacher):
    from pushstep.learn.checkpoint import load_checkpoint
    from pushstep.learn.train import Trainer
    from pushstep.learn.train_config import saved_config

    state = load_checkpoint(teacher.with_name("checkpoint.pt"))
    snapshot = load_checkpoint(teacher)  # the run's policy file, written with its checkpoint
    trainer = Trainer(saved_config(state["config"]))
    try:
        trainer.init_from(state, "teacher")
        trainer.take_actor_from(snapshot, "teacher policy")
        assert trainer.samples == state["samples"] and trainer.wall_s == state["wall_s"]
        trainer.init_from(state, "teacher")
        trainer.take_actor_from({**snapshot, "samples": state["samples"] + 64}, "a later snapshot")
        assert trainer.samples == state["samples"] + 64
    finally:
        trainer.close()


@pytest.mark.parametrize("path", sorted(SMOKE.parent.glob("distill*.toml")), ids=lambda p: p.name)
def test_every_committed_distill_config_still_loads(path):
    assert load_distill_config(path).total_samples > 0
