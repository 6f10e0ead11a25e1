"""Gymnasium view of the push-recovery environment, for SB3/skrl users (one agent per env).

``gymnasium.make("pushstep/PushRecovery-v0")`` gives one humanoid in its own scene. Its reward is Eq. 1
without the imitation term's discriminator (which needs the trainer): ``w_g r_balance + w_q r_quality``
plus ``w_i / 2`` (the imitation term at r_imit = 0), so its scale matches the paper's. A vector form comes with
gymnasium: ``gymnasium.make_vec(ENV_ID, num_envs=8, vectorization_mode="sync")``. For fast training use
:class:`pushstep.learn.envs.PushRecoveryEnv` directly: it is batched (one scene, one numpy call per step).
"""
from __future__ import annotations

from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np

from pushstep.learn.envs import EnvConfig, PushRecoveryEnv
from pushstep.learn.rewards import WEIGHTS

ENV_ID = "pushstep/PushRecovery-v0"


class PushRecoveryGymEnv(gym.Env):
    """Single-agent ``gymnasium.Env``: observation (960,) float32, action (33,) in [-1, 1]."""

    metadata = {"render_modes": []}

    def __init__(self, config: EnvConfig | None = None, seed: int | None = None):
        self.config = replace(config or EnvConfig(), n_envs=1, n_scenes=1)
        self._seed = 0 if seed is None else int(seed)
        reference = None
        if self.config.reference_start_probability > 0:
            from pushstep.learn.reference_states import packaged_reference_states

            reference = packaged_reference_states()
        self._env = PushRecoveryEnv(self.config, seed=self._seed, auto_reset=False, reference=reference)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self._env.obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self._env.act_dim,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None:  # a seeded reset restarts the world too (time, solver warm start): reproducible
            self._env.rng = np.random.default_rng(seed)
            for part in self._env.parts:
                part.sim.reset()
        obs = self._env.reset()
        return obs[0], {"push_force_N": float(self._env.push_force[0]), "wall": bool(self._env.wall_on[0])}

    def step(self, action):
        obs, rewards, terminated, truncated, info = self._env.step(np.asarray(action, dtype=float)[None])
        w_i, w_g, w_q = WEIGHTS
        reward = float(0.5 * w_i + w_g * rewards[0, 0] + w_q * rewards[0, 1])
        out = {"balance": float(rewards[0, 0]), "quality": float(rewards[0, 1]),
               "com": info["com"][0], "kinetic_energy": float(info["kinetic_energy"][0])}
        return obs[0], reward, bool(terminated[0]), bool(truncated[0]), out

    def close(self) -> None:
        self._env.close()


def register() -> None:
    """Register ``ENV_ID`` with gymnasium (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="pushstep.learn.gym_env:PushRecoveryGymEnv")


register()
