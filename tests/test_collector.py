from dataclasses import replace

import numpy as np
import torch

from pushstep.learn.collector import Collector
from pushstep.learn.envs import EnvConfig, PushRecoveryEnv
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
