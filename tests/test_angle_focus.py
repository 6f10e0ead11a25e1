import numpy as np
import pytest

from pushstep.learn.angle_focus import focus_probabilities, sample_angles, sector_of, update_fall_rates
from pushstep.learn.envs import EnvConfig, PushRecoveryEnv


def test_sector_of_wraps_a_full_circle_and_splits_it_evenly():
    angles = np.array([0.0, 22.4, 22.5, 359.9, 360.0, -10.0, 180.0])
    assert sector_of(angles, 0.0, 360.0, 16).tolist() == [0, 0, 1, 15, 0, 15, 8]
    assert sector_of(np.array([95.0, 100.0]), 90.0, 100.0, 2).tolist() == [1, 1]  # clipped at the top


def test_running_fall_rate_tends_to_the_observed_rate_of_its_sector_only():
    rates = np.zeros(4)
    rng = np.random.default_rng(0)
    fell = rng.random(4000) < 0.3
    rates = update_fall_rates(rates, np.full(4000, 2), fell, memory=0.02)
    assert rates[2] == pytest.approx(0.3, abs=0.1)
    assert rates[[0, 1, 3]].tolist() == [0.0, 0.0, 0.0]


def test_focus_probabilities_are_uniform_at_equal_rates_and_proportional_with_the_floor():
    assert focus_probabilities(np.zeros(4), 0.05).tolist() == [0.25] * 4
    p = focus_probabilities(np.array([0.45, 0.05, 0.0, 0.0]), 0.05)
    assert p.sum() == pytest.approx(1.0)
    assert p[0] / p[1] == pytest.approx(5.0) and p[2] == p[3] > 0


def test_zero_share_draws_what_the_uniform_draw_does():
    a = sample_angles(np.random.default_rng(5), 100, 0.0, 360.0, np.array([1.0, 0.0]), 0.0, 0.05)
    assert np.array_equal(a, np.random.default_rng(5).uniform(0.0, 360.0, 100))


def test_focused_share_of_the_draws_lands_where_the_falls_are():
    rates = np.zeros(16)
    rates[0] = 0.5  # the policy falls half the time when pushed from behind (0 to 22.5 deg)
    a = sample_angles(np.random.default_rng(1), 40_000, 0.0, 360.0, rates, share=0.5, floor=0.05)
    assert ((0 <= a) & (a < 360)).all()
    in_hard = np.mean(a < 22.5)
    p_hard = 0.55 / (0.5 + 16 * 0.05)
    assert in_hard == pytest.approx(0.5 * p_hard + 0.5 / 16, abs=0.01)


def test_env_rates_rise_in_the_sector_of_the_pushes_that_fell_and_survive_a_state_round_trip():
    cfg = EnvConfig(n_envs=2, n_scenes=1, episode_s=3.0, angle_focus_share=0.5, angle_focus_memory=0.5)
    env = PushRecoveryEnv(cfg, seed=0)
    # agent 0 pushed from behind hard enough to fall while holding the neutral pose, agent 1 not pushed
    env.reset({"angle": np.array([10.0, 100.0]), "force": np.array([400.0, 0.0]), "duration": np.ones(2),
               "onset": np.full(2, 0.1), "wall": np.zeros(2, bool)}, noise=False)
    for _ in range(60):
        _, _, term, _, _ = env.step(np.zeros((2, env.act_dim)))
        if term[0]:
            break
    assert term[0]
    assert env.angle_fall_rate[0] == pytest.approx(0.5) and env.angle_fall_rate[1:].sum() == 0.0
    state = env.get_state()
    env.angle_fall_rate[:] = 0.0
    env.set_state(state)
    assert env.angle_fall_rate[0] == pytest.approx(0.5)
    env.close()


def test_focus_waits_for_the_curriculum_force_it_is_switched_on_at():
    cfg = EnvConfig(n_envs=2, n_scenes=1, episode_s=3.0, angle_focus_share=1.0, angle_focus_from_N=100.0)
    env = PushRecoveryEnv(cfg, seed=0)
    env.angle_fall_rate[:] = 0.0
    env.angle_fall_rate[0] = 1.0  # every fall from behind: the focused draws land mostly in sector 0
    env.force_max = 90.0
    below = env._sample_pushes(4000)["angle"]
    env.force_max = 100.0
    at = env._sample_pushes(4000)["angle"]
    env.close()
    assert np.mean(below < 22.5) == pytest.approx(1 / 16, abs=0.02)
    assert np.mean(at < 22.5) == pytest.approx(1.05 / (1.0 + 16 * 0.05), abs=0.03)


def test_focus_config_is_validated():
    with pytest.raises(ValueError, match="angle_focus_share"):
        EnvConfig(angle_focus_share=1.5)
    with pytest.raises(ValueError, match="angle_focus_floor"):
        EnvConfig(angle_focus_share=0.5, angle_focus_floor=0.0)
    with pytest.raises(ValueError, match="angle_focus_memory"):
        EnvConfig(angle_focus_memory=0.0)
    with pytest.raises(ValueError, match="angle_focus_from_N"):
        EnvConfig(angle_focus_share=0.5, angle_focus_from_N=-1.0)
