from dataclasses import replace

import numpy as np
import pytest
import torch

from pushstep.learn.envs import EnvConfig, PushRecoveryEnv
from pushstep.learn.features import pose_windows, qpos_link_poses, reference_windows, sway_clips
from pushstep.learn.observations import heading_features, observation, yaw_matrix

torch.set_num_threads(1)


def small_env(**kw):
    cfg = EnvConfig(n_envs=4, n_scenes=2, episode_s=0.5, **kw)
    return PushRecoveryEnv(cfg, seed=3)


def test_step_shapes_time_out_and_bootstrap_obs():
    env = small_env(no_push_probability=1.0, joint_noise_rad=0.0)
    obs = env.reset()
    assert obs.shape == (4, env.obs_dim) and obs.dtype == np.float32
    truncated_any = False
    for _ in range(env.max_steps):
        obs, rew, term, trunc, info = env.step(np.zeros((4, env.act_dim)))
        assert rew.shape == (4, 2) and np.isfinite(rew).all()
        assert info["disc_windows"].shape[:2] == (4, 5)
        assert info["quality_terms"].shape == (4, 3)  # the quality column is the mean of its terms
        np.testing.assert_allclose(info["quality_terms"].mean(axis=1), rew[:, 1], rtol=1e-6)
        truncated_any |= trunc.any()
    assert truncated_any and not term.any()
    assert (env.episode_step == 0).all()  # auto-reset after the time-out
    assert info["final_obs"].shape == obs.shape and np.isfinite(info["final_obs"]).all()
    env.close()


def test_quality_column_weighs_its_terms_by_the_configured_shares():
    from pushstep.learn.rewards import RewardConfig

    shares = np.array([0.35, 0.5, 0.15])
    env = small_env(rewards=RewardConfig(quality_shares=tuple(shares)))
    env.reset()
    rng = np.random.default_rng(0)
    for _ in range(5):  # random actions: every term below 1 somewhere, so the shares matter
        _, rew, _, _, info = env.step(rng.uniform(-0.5, 0.5, (4, env.act_dim)))
        np.testing.assert_allclose(info["quality_terms"] @ shares, rew[:, 1], rtol=1e-6)
    assert not np.allclose(info["quality_terms"].mean(axis=1), rew[:, 1])
    env.close()


def test_zero_action_holds_neutral_and_balance_reward_near_max():
    env = small_env(no_push_probability=1.0, joint_noise_rad=0.0)
    env.reset()
    for _ in range(10):
        _, rew, term, _, _ = env.step(np.zeros((4, env.act_dim)))
    assert not term.any()
    assert (rew[:, 0] > 1.7).all() and (rew[:, 1] > 0.9).all()
    bad = np.zeros((4, env.act_dim))
    bad[2, 5] = np.nan
    with pytest.raises(ValueError, match="finite"):
        env.step(bad)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((3, env.act_dim)))
    env.close()


def test_strong_push_fells_pd_hold_and_terminates():
    env = PushRecoveryEnv(EnvConfig(n_envs=2, n_scenes=1, episode_s=5.0), seed=0, auto_reset=False)
    env.reset({"angle": np.zeros(2), "force": np.array([0.0, 400.0]), "duration": np.ones(2),
               "onset": np.full(2, 0.1), "wall": np.zeros(2, bool)}, noise=False)
    fell = np.zeros(2, bool)
    for _ in range(90):
        _, _, term, _, info = env.step(np.zeros((2, env.act_dim)))
        fell |= term
    assert fell.tolist() == [False, True]
    env.close()


def test_an_agents_reset_leaves_the_other_agents_histories_one_frame_apart():
    # Regression: a reset used to shift every agent's history a second time, so the others' latest frame
    # appeared twice (a frozen step in their observations and discriminator windows).
    env = small_env(no_push_probability=1.0)
    env.reset()
    env.episode_step[0] = env.max_steps - 3  # agent 0 times out alone
    saw_reset = False
    for _ in range(6):
        before = env.hist_pos.copy()
        obs, _, fell, cut, info = env.step(np.zeros((4, env.act_dim)))
        done = fell | cut
        saw_reset |= done[0] and not done[1:].any()
        kept = ~done
        np.testing.assert_array_equal(env.hist_pos[kept, :-1], before[kept, 1:])
        assert (np.abs(env.hist_pos[kept, -1] - env.hist_pos[kept, -2]).max(axis=(1, 2)) > 0).all()
        if done.any():  # a new episode starts from one frame repeated, and its observation says so
            assert (env.hist_pos[done] == env.hist_pos[done, -1:]).all()
            np.testing.assert_allclose(obs[done], env.observe()[done])
            assert not np.allclose(info["final_obs"][done], obs[done])
    assert saw_reset
    env.close()


def test_reading_some_agents_equals_reading_all_and_selecting():
    from pushstep.learn.envs import read_scene

    env = small_env()
    env.reset()
    for _ in range(3):
        env.step(np.random.default_rng(1).normal(0, 0.1, (4, env.act_dim)))
    sim = env.parts[0].sim
    everyone = read_scene(sim, env._feet)
    some = read_scene(sim, env._feet, np.array([1]))
    assert set(some) == set(everyone)
    for key, value in some.items():
        np.testing.assert_array_equal(value, everyone[key][[1]], err_msg=key)
    env.close()


def test_step_observations_and_windows_equal_the_separate_functions():
    env = small_env(no_push_probability=0.0)
    env.reset()
    rng = np.random.default_rng(2)
    for _ in range(6):
        obs, _, _, _, info = env.step(rng.normal(0, 0.2, (4, env.act_dim)))
    np.testing.assert_array_equal(info["final_obs"], env.observe())
    np.testing.assert_array_equal(info["disc_windows"], env.disc_windows())
    env.close()


def test_env_state_round_trip_is_exact():
    env = small_env()
    env.reset()
    actions = np.random.default_rng(0).normal(0, 0.05, (6, 4, env.act_dim))
    for a in actions[:3]:
        env.step(a)
    saved = env.get_state()
    first = [env.step(a)[:2] for a in actions[3:]]
    env.set_state(saved)
    second = [env.step(a)[:2] for a in actions[3:]]
    for (o1, r1), (o2, r2) in zip(first, second):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
    env.close()


def test_observation_is_heading_invariant():
    rng = np.random.default_rng(1)
    pos = rng.normal(size=(1, 4, 16, 3))
    rot = np.tile(np.eye(3), (1, 4, 16, 1, 1))
    vel = rng.normal(size=(1, 4, 16, 3))
    turn = yaw_matrix(np.array(0.7))
    shift = np.array([2.0, -1.0, 0.0])
    a = observation(pos, rot, vel, vel)
    b = observation(pos @ turn.T + shift, turn @ rot, vel @ turn.T, vel @ turn.T)
    np.testing.assert_allclose(a, b, atol=1e-5)


def test_heading_features_show_the_turn_that_link_features_cannot():
    np.testing.assert_allclose(heading_features(np.array([0.0, 0.5, np.pi]), np.zeros(3)),
                               [[1.0, 0.0], [np.cos(0.5), -np.sin(0.5)], [-1.0, 0.0]], atol=1e-6)
    env = small_env(observe_heading=True)
    try:
        plain = small_env()
        assert env.obs_dim == plain.obs_dim + 2
        plain.close()
        obs = env.reset(noise=False)
        np.testing.assert_allclose(obs[:, -2:], [[1.0, 0.0]] * env.n, atol=1e-4)  # facing the start heading
        env.heading0[:] += 0.4  # as if every agent had turned 0.4 rad clockwise since the start
        np.testing.assert_allclose(env.observe()[:, -2:], [[np.cos(0.4), np.sin(0.4)]] * env.n, atol=1e-4)
        np.testing.assert_allclose(env.observe()[:, :-2], obs[:, :-2], atol=1e-6)
    finally:
        env.close()


def test_the_preferred_leg_is_observed_drawn_per_episode_and_kept_by_a_checkpoint():
    cfg = EnvConfig(n_envs=16, n_scenes=1, episode_s=0.5, no_push_probability=1.0, observe_lead_leg=True)
    env, plain = PushRecoveryEnv(cfg, seed=3), small_env(observe_heading=False)
    try:
        assert env.obs_dim == plain.obs_dim + 1
        obs = env.reset()
        np.testing.assert_array_equal(obs[:, -1], env.lead_leg)
        assert set(np.unique(obs[:, -1])) == {-1.0, 1.0}  # both legs among 16 agents (p = 1 - 2^-15)
        first = env.lead_leg.copy()
        for _ in range(3):
            obs, *_ = env.step(np.zeros((env.n, env.act_dim)))
            np.testing.assert_array_equal(obs[:, -1], first)  # fixed within an episode
        saved = env.get_state()
        env.reset_agents(np.arange(env.n))
        assert not np.array_equal(env.lead_leg, first)  # a new draw for the new episodes
        env.set_state(saved)
        np.testing.assert_array_equal(env.observe()[:, -1], first)
        env.reset_agents(np.arange(2), pushes={"angle": np.zeros(2), "force": np.zeros(2), "duration": np.ones(2),
                                              "onset": np.ones(2), "wall": np.zeros(2, bool),
                                              "lead_leg": np.array([1.0, -1.0])})
        np.testing.assert_array_equal(env.lead_leg[:2], [1.0, -1.0])
    finally:
        env.close()
        plain.close()


def test_discriminator_windows_carry_the_preferred_leg_and_need_it_observed():
    with pytest.raises(ValueError, match="disc_lead_leg needs observe_lead_leg"):
        EnvConfig(disc_lead_leg=True)
    cfg = EnvConfig(n_envs=8, n_scenes=1, episode_s=0.5, no_push_probability=1.0, observe_lead_leg=True,
                    disc_lead_leg=True)
    env, plain = PushRecoveryEnv(cfg, seed=5), PushRecoveryEnv(replace(cfg, disc_lead_leg=False), seed=5)
    try:
        env.reset(), plain.reset()
        for _ in range(2):
            _, _, _, _, info = env.step(np.zeros((env.n, env.act_dim)))
            _, _, _, _, plain_info = plain.step(np.zeros((plain.n, plain.act_dim)))
        windows = info["disc_windows"]
        assert windows.shape == (*plain_info["disc_windows"].shape[:2], plain_info["disc_windows"].shape[2] + 1)
        np.testing.assert_array_equal(windows[..., -1], np.repeat(env.lead_leg[:, None], 5, axis=1))
        np.testing.assert_allclose(windows[..., :-1], plain_info["disc_windows"], atol=1e-6)
        np.testing.assert_array_equal(env.disc_windows(), windows)
    finally:
        env.close()
        plain.close()


def test_reference_windows_label_each_clip_by_its_leg_and_give_either_leg_for_0():
    clip = sway_clips(count=1, seconds=0.5)[0]
    plain = reference_windows([clip, clip], [30.0, 30.0], 30.0)
    labelled = reference_windows([clip, clip], [30.0, 30.0], 30.0, lead_legs=[-1.0, 0.0])
    per_clip = len(plain) // 2
    assert labelled.shape == (3 * per_clip, 5, plain.shape[2] + 1)
    np.testing.assert_array_equal(labelled[:, 0, -1], [-1.0] * per_clip + [1.0] * per_clip + [-1.0] * per_clip)
    np.testing.assert_allclose(labelled[per_clip:2 * per_clip, :, :-1], plain[per_clip:])
    with pytest.raises(ValueError, match="lead_legs"):
        reference_windows([clip], [30.0], 30.0, lead_legs=[0.5])


def test_turn_features_see_a_whole_body_turn_that_the_link_features_cannot():
    from scipy.spatial.transform import Rotation

    clip = sway_clips(count=1, seconds=0.5)[0]
    pos, rot = qpos_link_poses(clip[:5])
    turn = Rotation.from_euler("z", 0.7).as_matrix()
    turned_pos, turned_rot = pos @ turn.T + [0.3, -1.0, 0.0], turn @ rot
    plain = pose_windows(pos[None], rot[None], np.zeros(1))
    moved = pose_windows(turned_pos[None], turned_rot[None], np.zeros(1))
    np.testing.assert_allclose(moved[..., :-2], plain[..., :-2], atol=1e-6)  # heading-invariant link features
    np.testing.assert_allclose(np.arctan2(moved[..., -1], moved[..., -2]) - np.arctan2(plain[..., -1], plain[..., -2]),
                               0.7, atol=1e-5)
    windows = reference_windows([clip], [30.0], 30.0, heading_refs=[-0.7])
    assert windows.shape == (11, 5, 16 * 9 + 2)
    np.testing.assert_allclose(windows[0], pose_windows(pos[None], rot[None], np.array([-0.7]))[0], atol=1e-6)
    env = small_env(no_push_probability=1.0, joint_noise_rad=0.0, disc_heading=True, heading_offset_probability=1.0,
                    heading_offset_deg=60.0)
    env.reset()
    turns = np.arctan2(env.disc_windows()[:, :, -1], env.disc_windows()[:, :, -2])
    np.testing.assert_allclose(turns, env._heading_offset[:, None].repeat(5, 1), atol=1e-4)  # offset starts look turned
    assert np.abs(turns).max() > 0.05
    env.close()


def test_reference_windows_match_simulated_windows_of_same_pose():
    clips = sway_clips(count=1, seconds=1.0)
    windows = reference_windows(clips, [30.0], 30.0)
    assert windows.shape == (26, 5, 16 * 9)
    pos, rot = qpos_link_poses(clips[0][:5])
    np.testing.assert_allclose(pose_windows(pos[None], rot[None])[0], windows[0], atol=1e-6)
    env = small_env(no_push_probability=1.0, joint_noise_rad=0.0)
    env.reset()
    # the neutral stance of the sim matches the neutral clip frame (same features, kinematics identical)
    from pushstep.body.skeleton import skeleton
    p, r = qpos_link_poses(skeleton().neutral_qpos[None])
    sim = env.disc_windows()[0, -1]
    ref = pose_windows(p[None].repeat(5, 1), r[None].repeat(5, 1))[0, -1]
    np.testing.assert_allclose(sim, ref, atol=2e-3)
    env.close()


def test_action_smoothing_is_a_first_order_low_pass_from_the_start_pose():
    alpha = 0.6
    env = small_env(no_push_probability=1.0, joint_noise_rad=0.0, action_smoothing=alpha)
    env.reset()
    start = env.prev_targets.copy()
    actions = np.full((4, env.act_dim), 0.1)
    goal = env.targets(actions)
    for k in range(1, 4):
        env.step(actions)
        np.testing.assert_allclose(env.prev_targets, goal + alpha ** k * (start - goal), atol=1e-12)
    env.reset_agents(np.array([1]))
    np.testing.assert_allclose(env.prev_targets[1], start[1])  # a new episode starts from its start pose
    env.close()
    plain = small_env(no_push_probability=1.0)
    plain.reset()
    plain.step(actions)
    np.testing.assert_allclose(plain.prev_targets, plain.targets(actions))
    plain.close()


def test_config_validation():
    with pytest.raises(ValueError):
        EnvConfig(n_envs=5, n_scenes=2)
    with pytest.raises(ValueError):
        EnvConfig(push_force_N=(200.0, 70.0))
    with pytest.raises(ValueError, match="action_smoothing"):
        EnvConfig(action_smoothing=1.0)


def test_curriculum_needs_enough_episodes_and_moves_both_ways():
    env = small_env(curriculum_episodes=10, curriculum_start_N=40.0, curriculum_step_N=10.0)
    env._finished = {"fell": 0, "survived": 5}
    assert env.update_curriculum() == 1.0 and env.force_max == 40.0  # too few episodes: no decision
    env._finished = {"fell": 1, "survived": 9}
    env.update_curriculum()
    assert env.force_max == 50.0 and env._finished == {"fell": 0, "survived": 0}
    env._finished = {"fell": 8, "survived": 2}
    env.update_curriculum()
    assert env.force_max == 40.0
    env._finished = {"fell": 10, "survived": 0}
    env.update_curriculum()
    assert env.force_max == 40.0  # never below the start
    env.close()


@pytest.mark.parametrize("start_N,low_N", [(40.0, 0.0), (250.0, 70.0)])
def test_pushes_reach_the_low_force_once_the_curriculum_ends_even_if_it_started_there(start_N, low_N):
    env = small_env(curriculum_start_N=start_N, curriculum_final_N=250.0, no_push_probability=0.0)
    env.force_max = 250.0 if start_N == 250.0 else 40.0
    force = env._sample_pushes(4000)["force"]
    env.close()
    assert force.min() >= low_N and force.min() < low_N + 2.0 and force.max() <= env.force_max


def test_heading_limit_ends_a_turned_episode_as_a_fall_but_info_keeps_the_physical_fall():
    env = PushRecoveryEnv(EnvConfig(n_envs=4, n_scenes=2, no_push_probability=1.0, joint_noise_rad=0.0,
                                    heading_limit_deg=20.0), seed=3)
    env.reset()
    env.step(np.zeros((4, env.act_dim)))
    env.heading0[:2] -= np.deg2rad(30.0)  # agents 0 and 1 now stand turned 30 degrees from their start heading
    env.heading0[2] -= np.deg2rad(10.0)
    _, _, term, trunc, info = env.step(np.zeros((4, env.act_dim)))
    assert term.tolist() == [True, True, False, False] and not trunc.any()
    assert info["turned"].tolist() == [True, True, False, False] and not info["fallen"].any()
    assert env.episode_step.tolist() == [0, 0, 2, 2]  # the turned ones started new episodes
    env.close()
    with pytest.raises(ValueError, match="heading_limit_deg"):
        EnvConfig(heading_limit_deg=180.0)


def test_heading_limit_counts_beyond_a_turned_start_so_it_may_turn_back_but_not_further():
    env = PushRecoveryEnv(EnvConfig(n_envs=8, n_scenes=2, no_push_probability=1.0, joint_noise_rad=0.0,
                                    reference_start_probability=0.0, heading_offset_probability=1.0,
                                    heading_offset_deg=90.0, heading_limit_deg=20.0), seed=5)
    env.reset()
    # the offsets are drawn up to 90 deg, most beyond the 20 deg limit: none may end at the first step
    assert env.start_turn.max() > np.deg2rad(20.0)
    _, _, term, _, _ = env.step(np.zeros((8, env.act_dim)))
    assert not term.any()
    sign = np.sign(np.angle(np.exp(1j * (env.state["heading"] - env.heading0))))
    env.heading0[:4] -= sign[:4] * np.deg2rad(30.0)  # 0-3 now turned 30 deg further, 4-7 half way back
    env.heading0[4:] += sign[4:] * env.start_turn[4:] / 2
    _, _, term, _, info = env.step(np.zeros((8, env.act_dim)))
    assert info["turned"][:4].all() and term[:4].all()
    assert not info["turned"][4:].any() and not info["fallen"].any()
    env.close()


def test_heading_offset_starts_agents_turned_away_from_their_start_heading_in_training_only():
    cfg = EnvConfig(n_envs=8, n_scenes=2, no_push_probability=1.0, joint_noise_rad=0.0, observe_heading=True,
                    heading_offset_probability=1.0, heading_offset_deg=60.0)
    env = PushRecoveryEnv(cfg, seed=5)
    try:
        obs = env.reset()
        turn = np.angle(np.exp(1j * (env.state["heading"] - env.heading0)))
        assert np.all(np.abs(turn) <= np.radians(60.0) + 1e-9) and np.abs(turn).min() > 0.0
        assert np.ptp(turn) > np.radians(30.0)   # spread over the range, both ways
        np.testing.assert_allclose(obs[:, -2:], heading_features(env.state["heading"], env.heading0), atol=1e-6)
        _, _, _, _, info = env.step(np.zeros((8, env.act_dim)))
        np.testing.assert_allclose(info["heading_dev"], np.abs(turn), atol=0.01)  # r_heading's turn is the offset
        # given pushes (evaluation, trials) never move the start heading
        none = {"angle": np.zeros(8), "force": np.zeros(8), "duration": np.zeros(8), "onset": np.ones(8),
                "wall": np.zeros(8, bool)}
        env.reset(none)
        np.testing.assert_allclose(env.heading0, env.state["heading"], atol=1e-12)
    finally:
        env.close()
    with pytest.raises(ValueError, match="heading_offset_probability"):
        EnvConfig(heading_offset_probability=1.5)


def test_the_first_step_waits_for_the_onset_and_only_pushes_on_the_sagittal_line_await_it():
    from pushstep.learn.envs import LEAD_STEP_AWAITING, LEAD_STEP_BEFORE_ONSET, LEAD_STEP_DONE

    with pytest.raises(ValueError, match="lead_step_reward"):
        EnvConfig(lead_step_reward=1.0)
    cfg = EnvConfig(n_envs=4, n_scenes=1, episode_s=2.0, observe_lead_leg=True, lead_step_reward=3.0,
                    heading_offset_probability=0.0, reference_start_probability=0.0)
    env = PushRecoveryEnv(cfg, seed=2, auto_reset=False)
    try:
        env.reset({"angle": np.array([0.0, 180.0, 90.0, 10.0]), "force": np.array([80.0, 80.0, 80.0, 0.0]),
                   "duration": np.ones(4), "onset": np.full(4, 0.2), "wall": np.zeros(4, bool)}, noise=False)
        np.testing.assert_array_equal(env.lead_step_phase, [LEAD_STEP_BEFORE_ONSET] * 3 + [LEAD_STEP_DONE])
        for _ in range(int(0.3 * cfg.control_hz)):
            _, _, _, _, info = env.step(np.zeros((env.n, env.act_dim)))
        # the neutral stance keeps both feet down at 80 N for 0.1 s: the sagittal pushes still await a step
        assert info["foot_contact"][:3].all()
        np.testing.assert_array_equal(env.lead_step_phase, [LEAD_STEP_AWAITING] * 2 + [LEAD_STEP_DONE] * 2)
        saved = env.get_state()
        env.lead_step_phase[:] = LEAD_STEP_DONE
        env.set_state(saved)
        assert env.lead_step_phase[0] == LEAD_STEP_AWAITING
    finally:
        env.close()


def test_a_first_step_with_the_other_leg_becomes_the_preferred_leg_in_hindsight():
    from pushstep.body.skeleton import skeleton

    with pytest.raises(ValueError, match="lead_leg_hindsight"):
        EnvConfig(lead_leg_hindsight=True)
    names = skeleton().joint_names
    cfg = EnvConfig(n_envs=3, n_scenes=1, episode_s=2.0, observe_lead_leg=True, lead_leg_hindsight=True,
                    heading_offset_probability=0.0, reference_start_probability=0.0)
    env = PushRecoveryEnv(cfg, seed=2, auto_reset=False)
    try:
        # pushed from the front, left- and right-footed; pushed from the side (the push picks the leg there)
        env.reset({"angle": np.array([180.0, 180.0, 90.0]), "force": np.full(3, 80.0), "duration": np.ones(3),
                   "onset": np.full(3, 0.1), "wall": np.zeros(3, bool), "lead_leg": np.array([1.0, -1.0, 1.0])},
                  noise=False)
        lift_right = np.zeros((3, env.act_dim))
        lift_right[:, [names.index("right_hip_flex"), names.index("right_knee_flex")]] = 1.0
        relabels, first_steps = [], []
        for k in range(12):
            obs, _, _, _, info = env.step(lift_right if k >= 4 else np.zeros_like(lift_right))
            relabels.append(info["lead_leg_relabel"])
            first_steps.append(info["lead_first_step"])
        # every agent lifted its right foot for good; only the left-footed one on the sagittal line is relabelled
        assert not info["foot_contact"][:, 1].any()
        np.testing.assert_array_equal(np.sum(relabels, axis=0), [-1.0, 0.0, 0.0])
        np.testing.assert_array_equal(np.sum(first_steps, axis=0), [-1.0, -1.0, 0.0])
        np.testing.assert_array_equal(env.lead_leg, [-1.0, -1.0, 1.0])
        np.testing.assert_array_equal(obs[:, env.lead_leg_column], [-1.0, -1.0, 1.0])
    finally:
        env.close()


def test_capture_penalty_lowers_the_balance_column_only_once_a_held_stance_is_pushed_past_its_support():
    from pushstep.learn.rewards import RewardConfig

    pushes = {"angle": np.zeros(2), "force": np.array([0.0, 250.0]), "duration": np.ones(2),
              "onset": np.full(2, 0.2), "wall": np.zeros(2, bool)}
    columns = []
    for weight in (0.0, 1.0):
        env = PushRecoveryEnv(EnvConfig(n_envs=2, n_scenes=1, episode_s=2.0,
                                        rewards=RewardConfig(capture_weight=weight)), seed=0, auto_reset=False)
        env.reset(pushes, noise=False)
        columns.append(np.array([env.step(np.zeros((2, env.act_dim)))[1][:, 0] for _ in range(30)]))
        env.close()
    lost = columns[0] - columns[1]  # the same physics: the penalty is all the difference
    assert np.all(lost >= -1e-6)
    assert np.allclose(lost[:, 0], 0.0, atol=1e-6)  # never pushed: the XCoM stays over the feet
    assert np.allclose(lost[:6, 1], 0.0, atol=1e-6) and lost[:, 1].max() > 0.05  # before the onset none


def test_the_weight_shift_puts_a_still_stance_on_the_leg_that_does_not_step_and_mirrors_with_it():
    from pushstep.learn.envs import lead_leg_stance_offset
    from pushstep.learn.mirror import action_mirror

    offset = lead_leg_stance_offset(np.array([1.0, -1.0]), 0.05)
    np.testing.assert_allclose(action_mirror()(offset[:1]), offset[1:], atol=1e-12)  # the mirror image's leg
    cfg = EnvConfig(n_envs=2, n_scenes=1, episode_s=3.0, observe_lead_leg=True, lead_leg_weight_shift_rad=0.05)
    env = PushRecoveryEnv(cfg, seed=0, auto_reset=False)
    try:
        env.reset({"angle": np.zeros(2), "force": np.zeros(2), "duration": np.ones(2), "onset": np.ones(2),
                   "wall": np.zeros(2, bool), "lead_leg": np.array([1.0, -1.0])}, noise=False)
        for _ in range(45):  # 1.5 s, no push
            _, _, _, _, info = env.step(np.zeros((2, env.act_dim)))
        assert info["foot_contact"].all() and not info["fallen"].any()
        feet_y = env.state["sole_centres"][..., 1] - env.origin[:, 1:2]
        com_y = info["com"][:, 1]
        # preferred leg left: the CoM moves towards the right foot (y < 0), and the other way round, by as much
        assert com_y[0] < -0.02 and com_y[1] > 0.02 and abs(com_y[0] + com_y[1]) < 0.005
        assert feet_y[0, 1] < com_y[0] < 0.0 < com_y[1] < feet_y[1, 0]
    finally:
        env.close()
    with pytest.raises(ValueError, match="lead_leg_weight_shift_rad"):
        EnvConfig(lead_leg_weight_shift_rad=0.05)  # without the observed leg


def test_quiet_onset_scales_the_noise_from_before_a_sagittal_onset_to_the_first_step():
    from pushstep.learn.envs import LEAD_STEP_DONE

    for bad in (0.0, 1.5):
        with pytest.raises(ValueError, match="quiet_onset_scale"):
            EnvConfig(quiet_onset_scale=bad)
    with pytest.raises(ValueError, match="quiet_onset_lead_s"):
        EnvConfig(quiet_onset_lead_s=-0.1)
    with pytest.raises(ValueError, match="quiet_onset_antisymmetric"):
        EnvConfig(quiet_onset_antisymmetric=True)  # with the scale at 1 it would change nothing
    cfg = EnvConfig(n_envs=4, n_scenes=1, episode_s=2.0, quiet_onset_scale=0.25, quiet_onset_lead_s=0.3,
                    heading_offset_probability=0.0, reference_start_probability=0.0)
    env = PushRecoveryEnv(cfg, seed=2, auto_reset=False)
    try:
        env.reset({"angle": np.array([0.0, 180.0, 90.0, 0.0]), "force": np.array([80.0, 80.0, 80.0, 0.0]),
                   "duration": np.ones(4), "onset": np.full(4, 0.6), "wall": np.zeros(4, bool)}, noise=False)
        np.testing.assert_array_equal(env.exploration_scale(), np.ones(4))  # 0.6 s before the onset
        for _ in range(int(0.4 * cfg.control_hz)):  # 0.2 s before it
            env.step(np.zeros((env.n, env.act_dim)))
        np.testing.assert_array_equal(env.exploration_scale(), [0.25, 0.25, 1.0, 1.0])
        for _ in range(int(0.3 * cfg.control_hz)):  # 0.1 s into the push, both feet still down
            _, _, _, _, info = env.step(np.zeros((env.n, env.act_dim)))
        assert info["foot_contact"][:2].all()
        np.testing.assert_array_equal(env.exploration_scale(), [0.25, 0.25, 1.0, 1.0])
        env.lead_step_phase[0] = LEAD_STEP_DONE  # what the first step does (tested above)
        np.testing.assert_array_equal(env.exploration_scale(), [1.0, 0.25, 1.0, 1.0])
        env.config = replace(cfg, quiet_onset_from_N=env.force_max + 10.0)  # the curriculum not there yet
        np.testing.assert_array_equal(env.exploration_scale(), np.ones(4))
        env.config = replace(cfg, quiet_onset_from_N=env.force_max)
        np.testing.assert_array_equal(env.exploration_scale(), [1.0, 0.25, 1.0, 1.0])
    finally:
        env.close()
    with pytest.raises(ValueError, match="quiet_onset_from_N"):
        EnvConfig(quiet_onset_from_N=-1.0)
    off = PushRecoveryEnv(EnvConfig(n_envs=2, n_scenes=1), seed=0)
    try:
        np.testing.assert_array_equal(off.exploration_scale(), np.ones(2))
    finally:
        off.close()


def test_symmetric_starts_are_their_own_mirror_image_pushed_straight_on_without_wall_or_offset():
    from pushstep.learn.mirror import mirror_qpos

    cfg = EnvConfig(n_envs=16, n_scenes=2, wall_probability=1.0, heading_offset_probability=1.0,
                    joint_noise_rad=0.05, symmetric_start_share=1.0)
    env = PushRecoveryEnv(cfg, seed=11)
    try:
        env.reset()
        angles = env.push_status()["angle_deg"]
        assert set(np.unique(angles)) == {0.0, 180.0}
        assert not env.wall_on.any()
        np.testing.assert_allclose(env.heading0, env.state["heading"], atol=1e-12)
        for part in env.parts:
            scene = part.sim.scene
            for local in range(part.ids.stop - part.ids.start):
                qpos = scene.data.qpos[scene.index.qpos[local]]
                origin_y = scene.layout.positions[local, 1]
                np.testing.assert_allclose(mirror_qpos(qpos, origin_y), qpos, atol=1e-12)
        half = PushRecoveryEnv(replace(cfg, symmetric_start_share=0.5, wall_probability=0.0), seed=11)
        try:
            half.reset()
            off_line = ~np.isin(half.push_status()["angle_deg"], [0.0, 180.0])
            assert 0 < off_line.sum() < 16    # the rest keep the sampled angles
        finally:
            half.close()
    finally:
        env.close()
    with pytest.raises(ValueError, match="symmetric_start_share"):
        EnvConfig(symmetric_start_share=-0.1)


def _pd_hold_pushed(env, angles_deg, force_N=400.0, steps=120):
    """Push each agent of ``env`` (PD hold, no start noise) at ``angles_deg`` for 1 s from 0.1 s; which fell."""
    n = len(angles_deg)
    env.reset({"angle": np.asarray(angles_deg, float), "force": np.full(n, force_N), "duration": np.ones(n),
               "onset": np.full(n, 0.1), "wall": np.zeros(n, bool)}, noise=False)
    fell = np.zeros(n, bool)
    for _ in range(steps):
        _, _, term, _, _ = env.step(np.zeros((n, env.act_dim)))
        fell |= term
    return fell


@pytest.mark.parametrize("in_curriculum", [True, False])
def test_falls_under_the_quiet_onset_leave_the_curriculum_only_when_asked(in_curriculum):
    cfg = EnvConfig(n_envs=2, n_scenes=1, episode_s=5.0, quiet_onset_scale=0.25, no_push_probability=1.0,
                    quiet_onset_in_curriculum=in_curriculum)
    env = PushRecoveryEnv(cfg, seed=0)
    try:
        assert _pd_hold_pushed(env, [0.0, 90.0]).all()   # it falls either way; only the straight push was quiet
        assert env._finished == {"fell": 2 if in_curriculum else 1, "survived": 0}
        assert not env.had_quiet_onset.any()   # the new episodes start without it
    finally:
        env.close()


def test_sector_curriculum_caps_the_sampled_force_by_direction_and_off_draws_as_before():
    base = dict(n_envs=64, n_scenes=1, no_push_probability=0.0, reference_start_probability=0.0,
                curriculum_start_N=40.0, angle_focus_sectors=4)
    plain = PushRecoveryEnv(EnvConfig(**base), seed=3)
    capped = PushRecoveryEnv(EnvConfig(**base, sector_curriculum=True), seed=3)
    try:
        for env in (plain, capped):
            env.force_max = 200.0
        capped.sector_force_max[:] = [60.0, 300.0, 300.0, 300.0]  # sector 0: pushes from behind, within 45 deg
        capped.reset()
        plain.reset()
        angle, force = capped.push_status()["angle_deg"], capped.push_status()["force_N"]
        behind = np.mod(angle, 360.0) < 90.0
        assert behind.any() and (~behind).any()
        lo = capped._force_range()[0]
        assert (force[behind] <= 60.0 + 1e-9).all() and (force[behind] >= lo - 1e-9).all()
        np.testing.assert_array_equal(force[~behind], plain.push_status()["force_N"][~behind])
        np.testing.assert_array_equal(angle, plain.push_status()["angle_deg"])  # the same random stream
        np.testing.assert_array_equal(capped.sector_force_ceiling(), [60.0, 200.0, 200.0, 200.0])
    finally:
        plain.close()
        capped.close()


def test_a_fall_lowers_the_ceiling_of_its_own_direction_only():
    cfg = EnvConfig(n_envs=2, n_scenes=1, episode_s=5.0, no_push_probability=1.0, sector_curriculum=True,
                    sector_curriculum_episodes=1, angle_focus_sectors=4, curriculum_start_N=40.0)
    env = PushRecoveryEnv(cfg, seed=0)
    try:
        env.sector_force_max[:] = 150.0
        assert _pd_hold_pushed(env, [0.0, 0.0]).all()  # a PD hold pushed with 400 N from behind falls
        env.update_curriculum()
        np.testing.assert_array_equal(env.sector_force_max, [140.0, 150.0, 150.0, 150.0])
    finally:
        env.close()


def test_a_checkpoint_from_before_the_sector_curriculum_starts_its_ceilings_at_f_max():
    env = small_env(sector_curriculum=True)
    try:
        env.force_max = 180.0
        state = env.get_state()
        for key in ("sector_force_max", "_sector_fell", "_sector_survived"):
            del state[key]
        env.set_state(state)
        assert (env.sector_force_max == 180.0).all()
    finally:
        env.close()
