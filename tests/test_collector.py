from dataclasses import replace

import numpy as np
import pytest
import torch

from pushstep.learn.collector import Collector
from pushstep.learn.envs import EnvConfig, PushRecoveryEnv
from pushstep.learn.exploration_noise import antisymmetric_dimension
from pushstep.learn.mirror import action_mirror
from pushstep.learn.nets import Actor, ActorConfig


def _collector(seed: int = 3) -> Collector:
    env = PushRecoveryEnv(replace(EnvConfig(), n_envs=4, n_scenes=1, episode_s=0.5), seed=seed)
    return Collector(env, steps=10, reward_columns=3, fake_shape=(5, env.disc_windows().shape[-1]),
                     split_quality=False, noise_seed=seed + 1)


def test_a_collector_restored_from_a_state_collects_the_same_next_batch():
    torch.manual_seed(0)
    actor = Actor(*_collector().dims, ActorConfig(hidden=(32,), init_std=0.1))
    first = _collector()
    first.collect(actor)
    state = first.get_state()
    expected = first.collect(actor)
    second = _collector(seed=11)  # another history entirely, until the state arrives
    second.set_state(state)
    again = second.collect(actor)
    for name in ("obs", "actions", "rewards", "fell", "cut", "fake"):
        np.testing.assert_array_equal(getattr(again, name), getattr(expected, name), err_msg=name)
    assert again.force_max == expected.force_max
    first.close()
    second.close()


def test_time_outs_are_kept_for_bootstrapping_and_batches_chain():
    torch.manual_seed(0)
    collector = _collector()
    actor = Actor(*collector.dims, ActorConfig(hidden=(32,), init_std=0.05))
    ro = collector.collect(actor)
    # 0.5 s episodes at 30 Hz end after 15 steps: every agent that has not fallen times out once in 10 + 10 steps
    ro2 = collector.collect(actor)
    assert ro.cut.any() or ro2.cut.any()
    for t, ids, final in ro.final + ro2.final:
        assert final.shape == (len(ids), collector.dims[0])
    np.testing.assert_array_equal(ro2.obs[0], ro.obs[-1])
    assert ro.rewards[..., 0].max() == 0.0  # the imitation column is the learner's to fill
    collector.close()


def test_hindsight_relabels_the_steps_since_the_onset_within_the_episode():
    from pushstep.learn.collector import relabel_lead_legs

    lead = np.ones((6, 3))
    awaiting = np.zeros((6, 3), bool)
    relabel = np.zeros((6, 3))
    ended = np.zeros((6, 3), bool)
    awaiting[2:5, 0] = True  # agent 0: onset at step 2, stepped with the right leg at step 4
    relabel[4, 0] = -1.0
    awaiting[:3, 1] = True  # agent 1: awaiting since before the batch, stepped at step 2
    relabel[2, 1] = -1.0
    awaiting[0, 2] = True  # agent 2: an episode ended awaiting at step 0; the next one's onset at step 1
    ended[0, 2] = True
    awaiting[1:4, 2] = True
    relabel[3, 2] = -1.0
    out = relabel_lead_legs(lead, awaiting, relabel, ended)
    np.testing.assert_array_equal(out[:, 0], [1, 1, -1, -1, -1, 1])
    np.testing.assert_array_equal(out[:, 1], [-1, -1, -1, 1, 1, 1])
    np.testing.assert_array_equal(out[:, 2], [1, -1, -1, -1, 1, 1])
    np.testing.assert_array_equal(lead, np.ones((6, 3)))  # a copy


def test_first_step_runs_mark_the_onset_to_the_one_foot_step():
    from pushstep.learn.collector import first_step_runs

    awaiting = np.zeros((5, 2), bool)
    first_step = np.zeros((5, 2))
    awaiting[1:4, 0] = True
    first_step[3, 0] = 1.0  # agent 0: onset at step 1, first step (left) at step 3
    awaiting[:, 1] = True  # agent 1: still awaiting at the batch's end: nothing to mark
    runs = first_step_runs(awaiting, first_step, np.zeros((5, 2), bool))
    np.testing.assert_array_equal(runs[:, 0], [False, True, True, True, False])
    assert not runs[:, 1].any()


@pytest.mark.parametrize("antisymmetric", [False, True], ids=["all-noise", "antisymmetric-part"])
def test_quiet_onset_samples_the_actions_with_the_scaled_noise_and_records_the_scale(antisymmetric):
    cfg = replace(EnvConfig(), n_envs=8, n_scenes=1, episode_s=2.0, push_angle_deg=(0.0, 0.0),
                  push_onset_s=(0.1, 0.1), no_push_probability=0.0, reference_start_probability=0.0,
                  heading_offset_probability=0.0, quiet_onset_scale=0.25, quiet_onset_antisymmetric=antisymmetric)
    env = PushRecoveryEnv(cfg, seed=5)
    collector = Collector(env, steps=6, reward_columns=3, fake_shape=(5, env.disc_windows().shape[-1]),
                          split_quality=False, noise_seed=6)
    torch.manual_seed(0)
    actor = Actor(*collector.dims, ActorConfig(hidden=(32,), init_std=0.1))
    try:
        ro = collector.collect(actor)
    finally:
        collector.close()
    with torch.no_grad():
        dist = actor.distribution(torch.from_numpy(ro.obs[:-1].reshape(-1, ro.obs.shape[-1])))
        mean, std = dist.mean, dist.stddev
    z = (ro.actions.reshape(-1, ro.actions.shape[-1]) - mean.numpy()) / std.numpy()
    quiet = ro.noise_scale.reshape(-1) < 1.0
    assert quiet.mean() > 0.9  # every push is straight from behind, 0.2 s after the start at most
    assert set(np.unique(ro.noise_scale)) <= {0.25, 1.0}
    if not antisymmetric:
        np.testing.assert_allclose(z[quiet].std(), 0.25, rtol=0.1)
        return
    mirror = action_mirror()
    sym = 0.5 * (z + mirror(z))
    anti_dims = antisymmetric_dimension(mirror)
    # per sample, |P z|^2 has the mean (J - n_anti) (unscaled) and |(I - P) z|^2 the mean 0.25^2 n_anti
    np.testing.assert_allclose(np.mean(np.sum(sym[quiet] ** 2, axis=1)), z.shape[1] - anti_dims, rtol=0.15)
    np.testing.assert_allclose(np.mean(np.sum((z - sym)[quiet] ** 2, axis=1)), 0.25 ** 2 * anti_dims, rtol=0.15)
