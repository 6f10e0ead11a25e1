import numpy as np
import pytest
import torch

from pushstep.learn.envs import EnvConfig, PushRecoveryEnv
from pushstep.learn.fall_census import binned_fall_rates, fall_census, sector_fall_rates
from pushstep.learn.nets import Actor, ActorConfig


def test_binned_fall_rates_counts_each_bin_and_leaves_out_values_beyond_the_edges():
    values = np.array([5.0, 15.0, 15.0, 25.0, 99.0, -1.0])
    fell = np.array([True, False, True, True, True, True])
    rows = binned_fall_rates(values, fell, [0.0, 10.0, 20.0, 30.0, 40.0])
    assert [r["episodes"] for r in rows] == [1, 2, 1, 0]
    assert [r["fall_rate"] for r in rows] == [1.0, 0.5, 1.0, None]
    with pytest.raises(ValueError, match="edges"):
        binned_fall_rates(values, fell, [0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="shape"):
        binned_fall_rates(values, fell[:3], [0.0, 1.0])


def test_sectors_are_centred_on_their_direction_and_wrap_at_360():
    rows = sector_fall_rates(np.array([350.0, 10.0, 44.0, 180.0]), np.array([True, False, True, False]))
    assert rows[0] == {"centre_deg": 0.0, "episodes": 2, "fall_rate": 0.5}
    assert rows[1]["episodes"] == 1 and rows[4]["episodes"] == 1 and sum(r["episodes"] for r in rows) == 4


def _pd_hold_actor(env_config: EnvConfig) -> Actor:
    """An actor whose every action is ~0 (the PD servos hold the neutral stance) with negligible noise."""
    probe = PushRecoveryEnv(env_config, seed=0)
    actor = Actor(probe.obs_dim, probe.act_dim, ActorConfig(hidden=(16,), init_std=1e-4, min_std=1e-5))
    probe.close()
    with torch.no_grad():
        actor.mean_head.weight.zero_()
        actor.mean_head.bias.zero_()
    return actor


def test_a_pd_hold_survives_weak_pushes_and_falls_under_strong_ones():
    # Up to 20 N s (a 72 kg body's CoM at <= 0.28 m/s) the capture point stays within 9 cm of the ankles, on
    # the feet in every direction (a 30 N s push toward the heels already fells a held stance); 105-250 N s put
    # it 0.4-1.1 m beyond them, which no held stance survives.
    config = EnvConfig(n_envs=4, n_scenes=1, episode_s=2.5, push_onset_s=(0.2, 0.3), push_duration_s=(0.7, 1.0),
                       push_force_N=(150.0, 250.0), no_push_probability=0.0, joint_noise_rad=0.0,
                       wall_probability=0.0, curriculum_start_N=0.0, curriculum_final_N=250.0)
    actor = _pd_hold_actor(config)
    weak = fall_census(actor, config, force_max_N=20.0, episodes=12, seed=1)
    strong = fall_census(actor, config, force_max_N=250.0, episodes=12, seed=1)
    assert weak["neutral_pushed"]["episodes"] == 12 and weak["neutral_pushed"]["fall_rate"] == 0.0
    assert strong["neutral_pushed"]["fall_rate"] == 1.0
    rows = [r for r in strong["pushed_by_force_N"] if r["episodes"]]
    assert rows and all(r["low"] >= 150.0 for r in rows)  # at the end of the curriculum: push_force_N's range
    with pytest.raises(ValueError, match="force_max_N"):
        fall_census(actor, config, force_max_N=float("nan"))
