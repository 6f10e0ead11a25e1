import numpy as np
import torch

from pushstep.body.skeleton import skeleton
from pushstep.learn.envs import OBS_FRAMES, read_scene, targets_from_actions
from pushstep.learn.mirror import action_mirror, mirror_qpos, mirror_qvel, observation_mirror, symmetry_loss
from pushstep.learn.nets import Actor, ActorConfig
from pushstep.learn.observations import heading_features, observation, yaw_of
from pushstep.world.layouts import grid
from pushstep.world.push import PushSchedule
from pushstep.world.scene import build_scene
from pushstep.world.sim import Simulation

torch.set_num_threads(1)


def test_mirrors_are_involutions():
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(3, OBS_FRAMES * 16 * 15 + 2))
    m = observation_mirror(OBS_FRAMES, True)
    np.testing.assert_array_equal(m(m(obs)), obs)
    a = rng.normal(size=(3, skeleton().dof))
    np.testing.assert_array_equal(action_mirror()(action_mirror()(a)), a)
    assert not np.allclose(m(obs), obs)


def test_the_mirror_of_a_left_footed_agent_is_right_footed():
    rng = np.random.default_rng(1)
    obs = rng.normal(size=(3, OBS_FRAMES * 16 * 15 + 3))
    m, plain = observation_mirror(OBS_FRAMES, True, True), observation_mirror(OBS_FRAMES, True)
    np.testing.assert_array_equal(m(obs)[:, :-1], plain(obs[:, :-1]))  # the body and heading as before
    np.testing.assert_array_equal(m(obs)[:, -1], -obs[:, -1])
    np.testing.assert_array_equal(m(m(obs)), obs)


def _observe(history):
    pos, rot, lin, ang = (np.stack(h[-OBS_FRAMES:], axis=1) for h in history)
    obs = observation(pos, rot, lin, ang)
    return np.concatenate([obs, heading_features(yaw_of(rot[:, -1, 0]), np.zeros(len(obs)))], axis=1)


def test_the_mirrored_state_under_mirrored_actions_follows_the_mirrored_trajectory():
    # Two agents 6 m apart; the second starts as the first's mirror image and gets the mirrored PD targets.
    # The physics is symmetric, so its observations stay the mirror of the first's: this checks the signs
    # of the joint map (an unflipped lateral joint bends the wrong way) and the link-feature map at once.
    sk = skeleton()
    scene = build_scene(grid(2, spacing=6.0))
    sim = Simulation(scene, PushSchedule.none(2))
    rng = np.random.default_rng(1)
    qpos = sk.neutral_qpos.copy()
    low, high = sk.joint_range.T
    qpos[7:] = np.clip(qpos[7:] + rng.normal(0, 0.08, sk.dof), low, high)
    qpos[3:7] = [np.cos(0.1), 0.02, 0.03, np.sin(0.1)]
    qpos[3:7] /= np.linalg.norm(qpos[3:7])
    qvel = np.concatenate([[0.2, 0.1, 0.0, 0.1, -0.2, 0.3], rng.normal(0, 0.3, sk.dof)])
    origin = scene.layout.positions
    first = qpos.copy()
    first[:2] += origin[0]
    second = mirror_qpos(qpos)
    second[:2] += origin[1]
    sim.reset(np.stack([first, second]))
    scene.data.qvel[scene.index.qvel] = np.stack([qvel, mirror_qvel(qvel)])
    import mujoco

    mujoco.mj_step1(scene.model, scene.data)
    feet = [sk.body_index("left_foot"), sk.body_index("right_foot")]
    history = [[], [], [], []]
    mirror = observation_mirror(OBS_FRAMES, True)
    for step in range(12):
        state = read_scene(sim, feet)
        for h, key in zip(history, ("pos", "rot", "lin_vel", "ang_vel")):
            h.append(state[key])
            while len(h) < OBS_FRAMES:
                h.insert(0, state[key])
        obs = _observe(history)
        np.testing.assert_allclose(obs[1], mirror(obs[0]), atol=2e-3, err_msg=f"step {step}")
        action = rng.normal(0, 0.3, sk.dof)
        sim.set_targets(targets_from_actions(np.stack([action, action_mirror()(action)])))
        sim.control_step()
    assert np.abs(obs[0] - obs[1]).max() > 0.05  # the two are not simply equal


def test_symmetry_loss_is_zero_for_a_mirror_symmetric_actor_only():
    torch.manual_seed(0)
    dim = OBS_FRAMES * 16 * 15 + 2
    m = observation_mirror(OBS_FRAMES, True)
    actor = Actor(dim, skeleton().dof, ActorConfig(hidden=(32,)))
    obs = torch.randn(64, dim)
    assert symmetry_loss(actor, obs, m) > 1e-8

    class Symmetrised(torch.nn.Module):  # 0.5 (pi(s) + M pi(M s)) is symmetric by construction
        def distribution(self, o):
            mean = 0.5 * (actor.distribution(o).mean + action_mirror()(actor.distribution(m(o)).mean))
            return torch.distributions.Normal(mean, torch.ones_like(mean))

    assert symmetry_loss(Symmetrised(), obs, m) < 1e-10
