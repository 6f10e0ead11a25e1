import numpy as np
import pytest

from pushstep.body.skeleton import skeleton
from pushstep.learn.envs import EnvConfig, PushRecoveryEnv
from pushstep.learn.reference_states import packaged_reference_states, reference_states


def _walking_clip(speed, yaw, fps=30.0, frames=12):
    """Neutral pose gliding at ``speed`` (m/s) along +x while facing ``yaw``, one knee bending steadily."""
    sk = skeleton()
    q = np.tile(sk.neutral_qpos, (frames, 1))
    t = np.arange(frames) / fps
    q[:, 0] = 0.3 + speed * t
    q[:, 1] = -0.2
    q[:, 3:7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
    knee = sk.joint_names.index("left_knee_flex")
    q[:, 7 + knee] += 0.5 * t
    return q, knee


def test_velocities_are_the_clip_rates_and_roots_start_at_the_origin():
    q, knee = _walking_clip(1.2, 0.7)
    ref = reference_states([q], [30.0], [True])
    assert len(ref) == len(q) - 2 and ref.wall.all()
    np.testing.assert_allclose(ref.qvel[:, 0], 1.2, atol=1e-9)      # world-frame root velocity
    np.testing.assert_allclose(ref.qvel[:, 1:6], 0.0, atol=1e-9)
    np.testing.assert_allclose(ref.qvel[:, 6 + knee], 0.5, atol=1e-9)
    np.testing.assert_allclose(ref.qpos[:, 0], 1.2 * np.arange(1, len(q) - 1) / 30.0, atol=1e-9)
    np.testing.assert_allclose(ref.qpos[:, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(ref.heading0, 0.7, atol=1e-9)


def test_env_starts_from_reference_states_when_asked():
    ref = packaged_reference_states()
    cfg = EnvConfig(n_envs=4, n_scenes=1, reference_start_probability=1.0, joint_noise_rad=0.0)
    env = PushRecoveryEnv(cfg, seed=3, reference=ref)
    try:
        env.reset()
        data, index = env.parts[0].sim.scene.data, env.parts[0].sim.scene.index
        qpos, qvel = data.qpos[index.qpos], data.qvel[index.qvel]
        # each agent's joints and velocities are one of the reference frames
        for a in range(4):
            match = np.all(np.isclose(ref.qpos[:, 7:], qpos[a, 7:]), axis=1) & \
                np.all(np.isclose(ref.qvel, qvel[a]), axis=1)
            assert match.any()
        assert env.from_reference.all()
        np.testing.assert_allclose(env.heading0, ref.heading0[0], atol=0.05)
    finally:
        env.close()
    with pytest.raises(ValueError, match="reference"):
        PushRecoveryEnv(cfg, seed=0)


def test_frames_inside_the_push_are_not_start_states():
    q, _ = _walking_clip(1.0, 0.0, frames=30)
    ref = reference_states([q], [30.0], [False], [(0.3, 0.6)])
    times = np.round(ref.qpos[:, 0] / 1.0 * 30.0)  # root x advances 1/30 m per frame: the frame index
    assert len(ref) == 28 - 10  # interior frames 1..28, minus frames 9..18 (0.3 s <= t <= 0.6 s)
    assert not np.any((times >= 9) & (times <= 18))
    with pytest.raises(ValueError, match="push interval"):
        reference_states([q], [30.0], [False], [])


def test_turning_clips_get_the_asked_share_of_reference_starts():
    q, _ = _walking_clip(0.5, 0.0, frames=20)
    turned, _ = _walking_clip(0.5, 1.0, frames=20)
    ref = reference_states([q, turned], [30.0, 30.0], [False, False], target_headings=[None, 1.5],
                           turning=[False, True])
    assert ref.turning.tolist() == [False] * 18 + [True] * 18
    np.testing.assert_allclose(ref.heading0, [0.0] * 18 + [1.5] * 18)   # the turn's reference is its target
    for share in (1.0, 1e-9):   # (0 would draw all frames alike)
        cfg = EnvConfig(n_envs=8, n_scenes=2, reference_start_probability=1.0, reference_turn_share=share,
                        joint_noise_rad=0.0)
        env = PushRecoveryEnv(cfg, seed=1, reference=ref)
        try:
            env.reset()
            expected = 1.5 if share == 1.0 else 0.0
            np.testing.assert_allclose(env.heading0, expected, atol=1e-9)
        finally:
            env.close()
    with pytest.raises(ValueError, match="turning flag"):
        reference_states([q], [30.0], [False], turning=[])


def test_only_clips_whose_push_leaves_the_leg_free_are_labelled_by_their_first_step():
    from types import SimpleNamespace

    from pushstep.learn.reference_states import clip_lead_legs

    def clip(angle, foot):
        steps = [{"foot": foot}] if foot else []
        return SimpleNamespace(meta=SimpleNamespace(push_angle_deg=angle, extra={"steps": steps}))

    clips = [clip(0.0, "left"), clip(360.0, "right"), clip(0.0, None), clip(90.0, "left"), clip(90.0, "left"),
             clip(None, "right")]
    # straight behind both feet step first (0 and 360 deg are one direction); sideways the push picks the left
    assert clip_lead_legs(clips) == [1.0, -1.0, 0.0, 0.0, 0.0, 0.0]


def test_frames_under_a_push_are_kept_with_the_rest_of_that_push_when_asked():
    q, _ = _walking_clip(1.0, 0.5, frames=30)
    ref = reference_states([q], [30.0], [False], [(0.3, 0.6)], push_forces=[(90.0, 120.0)])
    assert len(ref) == 28  # every interior frame
    index = np.round(ref.qpos[:, 0] * 30.0).astype(int)
    under = (index >= 9) & (index < 18)  # 0.3 s <= t < 0.6 s: at 0.6 s the push is over
    np.testing.assert_array_equal(ref.pushed, under)
    np.testing.assert_allclose(ref.push_left_s[under], 0.6 - index[under] / 30.0, atol=1e-9)
    np.testing.assert_allclose(ref.push_angle_deg[under], np.degrees(0.5) + 90.0)  # world direction
    assert np.isnan(ref.push_angle_deg[~under]).all() and np.all(ref.push_force_N == np.where(under, 120.0, 0.0))
    assert not reference_states([q], [30.0], [False], [(0.3, 0.6)]).pushed.any()


def _pushed_starts():
    from pushstep.learn.reference_states import clip_states
    from pushstep.motion.synth import load_dataset

    clips = [c for c in load_dataset() if c.meta.duration_s == 1.0 and c.meta.push_angle_deg in (0.0, 135.0)]
    return clip_states(clips, keep_pushed=True)


def test_a_start_under_a_clip_push_is_pushed_on_with_its_force_for_the_rest_of_it():
    ref = _pushed_starts()
    cfg = EnvConfig(n_envs=6, n_scenes=1, reference_start_probability=1.0, reference_pushed_share=1.0,
                    joint_noise_rad=0.0)
    env = PushRecoveryEnv(cfg, seed=5, reference=ref, auto_reset=False)
    try:
        env.reset()
        sim = env.parts[0].sim
        data, index = sim.scene.data, sim.scene.index
        qpos = data.qpos[index.qpos]
        rows = [int(np.flatnonzero(np.all(np.isclose(ref.qpos[:, 7:], qpos[a, 7:]), axis=1) & ref.pushed)[0])
                for a in range(6)]
        np.testing.assert_allclose(sim.pushes.force_N, ref.push_force_N[rows])
        t0 = data.time
        for _ in range(6):  # 0.2 s
            env.step(np.zeros((6, env.act_dim)))
        elapsed = data.time - t0
        # the impulse the push delivered: its force times the time it acted, from the first physics step on
        expected = ref.push_force_N[rows] * np.minimum(elapsed, ref.push_left_s[rows])
        np.testing.assert_allclose(np.linalg.norm(sim.applied_impulse[:, :2], axis=1), expected,
                                   atol=ref.push_force_N.max() * sim.scene.model.opt.timestep * 1.01)
        direction = np.degrees(np.arctan2(sim.applied_impulse[:, 1], sim.applied_impulse[:, 0]))
        np.testing.assert_allclose(np.cos(np.radians(direction - ref.push_angle_deg[rows])), 1.0, atol=1e-6)
        assert env.from_reference.all()
    finally:
        env.close()


def test_pushed_starts_need_frames_under_a_push():
    cfg = EnvConfig(n_envs=2, n_scenes=1, reference_start_probability=1.0, reference_pushed_share=0.5)
    q, _ = _walking_clip(1.0, 0.0, frames=30)
    with pytest.raises(ValueError, match="reference_pushed_share"):
        PushRecoveryEnv(cfg, seed=0, reference=reference_states([q], [30.0], [False], [(0.3, 0.6)]))
    with pytest.raises(ValueError, match="reference_pushed_share"):
        EnvConfig(reference_pushed_share=1.5)


def test_without_the_share_no_start_is_drawn_under_a_push():
    ref = _pushed_starts()
    env = PushRecoveryEnv(EnvConfig(n_envs=16, n_scenes=1, reference_start_probability=1.0, joint_noise_rad=0.0),
                          seed=2, reference=ref, auto_reset=False)
    try:
        env.reset()
        data, index = env.parts[0].sim.scene.data, env.parts[0].sim.scene.index
        qpos = data.qpos[index.qpos]
        for a in range(16):
            match = np.all(np.isclose(ref.qpos[:, 7:], qpos[a, 7:]), axis=1) & np.all(
                np.isclose(ref.qvel, data.qvel[index.qvel][a]), axis=1)
            assert match.any() and not ref.pushed[match].any()
    finally:
        env.close()
