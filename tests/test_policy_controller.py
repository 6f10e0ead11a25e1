"""The deployed controller (``load_controller``) must drive a scene exactly as the training env does."""
import dataclasses

import numpy as np
import pytest
import torch

from pushstep.experiments.pretrain_eval import deterministic, load_policy
from pushstep.learn.envs import EnvConfig, PushRecoveryEnv
from pushstep.learn.nets import Actor, ActorConfig
from pushstep.learn.policy import load_controller

torch.set_num_threads(1)


def _policy_file(tmp_path, env_config: EnvConfig):
    env = PushRecoveryEnv(env_config, seed=0)
    torch.manual_seed(0)
    actor_cfg = ActorConfig(hidden=(32, 32))
    actor = Actor(env.obs_dim, env.act_dim, actor_cfg)
    with torch.no_grad():  # a policy that visibly moves the joints, not one that holds the neutral pose
        actor.mean_head.weight.normal_(0.0, 0.05)
        actor.mean_head.bias.normal_(0.0, 0.1)
    path = tmp_path / "policy.pt"
    torch.save({"actor": actor.state_dict(), "actor_config": dataclasses.asdict(actor_cfg), "obs_dim": env.obs_dim,
                "act_dim": env.act_dim, "env_config": dataclasses.asdict(env_config)}, path)
    env.close()
    return path


@pytest.mark.parametrize("smoothing,observe_heading,lead_leg", [(0.0, False, False), (0.5, False, False),
                                                                 (0.5, True, False), (0.5, True, True)])
def test_controller_reproduces_the_env_targets(tmp_path, smoothing, observe_heading, lead_leg):
    cfg = EnvConfig(n_envs=2, n_scenes=1, episode_s=2.0, no_push_probability=1.0, joint_noise_rad=0.0,
                    action_smoothing=smoothing, observe_heading=observe_heading, observe_lead_leg=lead_leg)
    path = _policy_file(tmp_path, cfg)
    actor, loaded_cfg, _ = load_policy(path)
    assert loaded_cfg.action_smoothing == smoothing
    act = deterministic(actor)
    env = PushRecoveryEnv(cfg, seed=1, auto_reset=False)
    obs = env.reset(noise=False)
    if lead_leg:
        env.lead_leg[:] = [1.0, -1.0]
        obs = env.observe()
        with pytest.raises(ValueError, match="lead_leg"):
            load_controller(path, lead_leg=np.array([1.0, 0.0]))(env.parts[0].sim)
    control = load_controller(path, lead_leg=env.lead_leg.copy() if lead_leg else None)
    sim = env.parts[0].sim
    previous = env.prev_targets.copy()
    for _ in range(8):
        expected = control(sim)  # reads the scene the env is about to step
        obs, *_ = env.step(act(obs))
        np.testing.assert_allclose(env.prev_targets, expected, atol=1e-5)
        assert np.abs(env.prev_targets - previous).max() > 1e-3
        previous = env.prev_targets.copy()
    env.close()
