import gymnasium as gym
import numpy as np

import pushstep.learn.gym_env  # noqa: F401  (registers the id)
from pushstep.learn.envs import EnvConfig
from pushstep.learn.gym_env import ENV_ID


def test_gym_env_api():
    env = gym.make(ENV_ID, config=EnvConfig(episode_s=0.3, no_push_probability=1.0))
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs.astype(np.float32)) and "push_force_N" in info
    total = 0.0
    for _ in range(20):
        obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, np.float32))
        total += reward
        if terminated or truncated:
            break
    assert truncated and not terminated
    assert 0.5 < total / 9 <= 1.0
    env.close()


def test_passes_gymnasium_env_checker():
    from gymnasium.utils.env_checker import check_env

    from pushstep.learn.gym_env import PushRecoveryGymEnv

    check_env(PushRecoveryGymEnv(EnvConfig(episode_s=0.5)), skip_render_check=True)


def test_vector_form():
    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="sync", config=EnvConfig(episode_s=0.3))
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (2, 960)
    _, reward, _, _, _ = envs.step(np.zeros((2, 33), np.float32))
    assert reward.shape == (2,)
    envs.close()
