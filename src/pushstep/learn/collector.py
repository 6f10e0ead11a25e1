"""Collecting batches of experience: the push env, its current observations and the action noise, stepped
with a fixed policy (:class:`Collector`). The trainer runs it on its own thread while it updates the networks.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from pushstep.learn.envs import PushRecoveryEnv
from pushstep.learn.exploration_noise import shape_noise
from pushstep.learn.inference import FrozenActor
from pushstep.learn.mirror import action_mirror
from pushstep.learn.nets import Actor


@dataclass
class Rollout:
    """One batch of experience (T steps x N envs); the imitation column of ``rewards`` is filled by the learner."""

    obs: np.ndarray
    """(T + 1, N, obs_dim) observations; the last one follows the last step."""
    actions: np.ndarray
    """(T, N, act_dim) actions taken."""
    rewards: np.ndarray
    """(T, N, K) reward columns (imitation, balance, quality or its terms); the first is left zero."""
    fell: np.ndarray
    """(T, N) the step ended the episode: a fall, or a turn past EnvConfig.heading_limit_deg."""
    cut: np.ndarray
    """(T, N) the step ended in a time-out."""
    fake: np.ndarray
    """(T, N, 5, F) discriminator windows of the policy's motion."""
    final: list = field(default_factory=list)
    """(t, env ids, pre-reset observations) of the time-outs, for bootstrapping."""
    physics_s: float = 0.0
    """Seconds spent in env.step."""
    collect_s: float = 0.0
    """Seconds the collection took."""
    survival: float = float("nan")
    """Survival rate of the pushed episodes that ended during the collection."""
    force_max: float = 0.0
    """Curriculum maximum force after the collection."""
    turned: int = 0
    """Episodes ended by the heading limit (standing, but turned too far) during the collection."""
    com_speed: np.ndarray | None = None
    """(T, N) horizontal CoM speed after each step, m/s (None in checkpoints older than session 15)."""
    double_support: np.ndarray | None = None
    """(T, N) both feet on the ground after each step."""
    unstable_resets: int = 0
    """The env's count of physics steps MuJoCo found unstable, so far (after the collection)."""
    first_steps: int = 0
    """One-foot first steps after a push on the sagittal line during the collection (``EnvConfig.lead_step_reward``
    or ``lead_leg_hindsight``)."""
    relabelled: int = 0
    """Of those, the steps with the other leg than the preferred one, relabelled in hindsight
    (``EnvConfig.lead_leg_hindsight``); half of ``first_steps`` while the policy ignores the leg."""
    first_step_frames: np.ndarray | None = None
    """(T, N) the steps from a sagittal push's onset to the agent's first one-foot step
    (:func:`first_step_runs`; ``EnvConfig.lead_leg_hindsight``, else None)."""
    stance_gap_m: np.ndarray | None = None
    """(T, N) after each step, how far the capture point lies outside a stance on both feet, metres
    (:func:`~pushstep.learn.rewards.stance_capture_gap`; None where no reward uses it
    (``RewardConfig.needs_stance_gap``) and in checkpoints older than session 34)."""
    angle_fall_rate: np.ndarray | None = None
    """The env's running fall rate per push-direction sector after the collection (None before session 24)."""
    sector_force_ceiling: np.ndarray | None = None
    """The env's force ceiling per push-direction sector after the collection (F_max everywhere without
    ``EnvConfig.sector_curriculum``; None in rollouts older than session 41)."""
    noise_scale: np.ndarray | None = None
    """(T, N) multiplier of the exploration noise each action was sampled with (``EnvConfig.quiet_onset_scale``,
    on the noise's antisymmetric part only with ``quiet_onset_antisymmetric``; None where it is off: 1 everywhere)."""


def _run_start(awaiting: np.ndarray, ended: np.ndarray, t: int, i: int) -> int:
    """The first step of agent ``i``'s run of ``awaiting`` steps that ends at step ``t``, within its episode."""
    start = t
    while start > 0 and awaiting[start - 1, i] and not ended[start - 1, i]:
        start -= 1
    return start


def relabel_lead_legs(lead: np.ndarray, awaiting: np.ndarray, relabel: np.ndarray, ended: np.ndarray) -> np.ndarray:
    """Hindsight relabelling (``EnvConfig.lead_leg_hindsight``) of the preferred leg observed at each step: where
    ``relabel[t, i]`` names a leg (+1 / -1), that leg replaces ``lead[t', i]`` for step t and every step before it
    back to the first of its run of ``awaiting`` steps in the same episode (the push's onset, or the batch's first
    step).

    ``lead``: (T, N) observed leg at each step's start; ``awaiting``, ``relabel``: (T, N) the env's
    ``info["lead_awaiting"]`` and ``info["lead_leg_relabel"]`` of each step; ``ended``: (T, N) the step ended its
    episode. Returns a relabelled copy."""
    out = np.array(lead, copy=True)
    awaiting, ended = np.asarray(awaiting, bool), np.asarray(ended, bool)
    for t, i in zip(*np.nonzero(relabel)):
        out[_run_start(awaiting, ended, t, i):t + 1, i] = relabel[t, i]
    return out


def first_step_runs(awaiting: np.ndarray, first_step: np.ndarray, ended: np.ndarray) -> np.ndarray:
    """(T, N) the steps from a sagittal push's onset (or the batch's first step) to the agent's first one-foot
    step, that step included; ``first_step``: (T, N) the env's ``info["lead_first_step"]`` (nonzero on the step a
    foot alone has been off the ground long enough), the rest as in :func:`relabel_lead_legs`."""
    runs = np.zeros(np.shape(awaiting), bool)
    awaiting, ended = np.asarray(awaiting, bool), np.asarray(ended, bool)
    for t, i in zip(*np.nonzero(first_step)):
        runs[_run_start(awaiting, ended, t, i):t + 1, i] = True
    return runs


class Collector:
    """Steps ``env`` with a policy for ``steps`` control steps a batch, from observations ``obs``."""

    def __init__(self, env: PushRecoveryEnv, steps: int, reward_columns: int, fake_shape: tuple[int, ...],
                 split_quality: bool, noise_seed: int):
        self.env = env
        self.steps = steps
        self.reward_columns = reward_columns
        self.fake_shape = tuple(fake_shape)
        self.split_quality = split_quality
        self.obs = env.reset()
        self.action_gen = torch.Generator().manual_seed(noise_seed)

    @property
    def dims(self) -> tuple[int, int]:
        """(observation size, action size)."""
        return self.env.obs_dim, self.env.act_dim

    def collect(self, policy: Actor) -> Rollout:
        """``steps`` env steps with actions sampled from ``policy``; the observations carry on to the next batch."""
        env, steps, n = self.env, self.steps, self.env.n
        t0 = time.perf_counter()
        ro = Rollout(obs=np.empty((steps + 1, n, env.obs_dim), np.float32),
                     actions=np.empty((steps, n, env.act_dim), np.float32),
                     rewards=np.zeros((steps, n, self.reward_columns), np.float32), fell=np.zeros((steps, n), bool),
                     cut=np.zeros((steps, n), bool), fake=np.empty((steps, n) + self.fake_shape, np.float32),
                     com_speed=np.empty((steps, n), np.float32), double_support=np.empty((steps, n), bool),
                     stance_gap_m=np.empty((steps, n), np.float32) if env.config.rewards.needs_stance_gap else None)
        frozen = FrozenActor(policy)  # the policy does not change during a collection
        if env.config.quiet_onset_scale < 1.0:
            ro.noise_scale = np.ones((steps, n), np.float32)
        noise_mirror = action_mirror() if env.config.quiet_onset_antisymmetric else None
        hindsight = env.config.lead_leg_hindsight
        if hindsight:
            awaiting, relabel, first_step = np.zeros((steps, n), bool), np.zeros((steps, n)), np.zeros((steps, n))
        for t in range(steps):
            ro.obs[t] = self.obs
            mean, std = frozen.mean_and_std(torch.from_numpy(self.obs))
            noise = torch.randn(mean.shape, generator=self.action_gen)
            if ro.noise_scale is not None:
                ro.noise_scale[t] = env.exploration_scale()
                noise = shape_noise(noise, torch.from_numpy(ro.noise_scale[t]), noise_mirror)
            ro.actions[t] = (mean + std * noise).numpy()
            p0 = time.perf_counter()
            self.obs, r, ro.fell[t], ro.cut[t], info = env.step(ro.actions[t])
            ro.physics_s += time.perf_counter() - p0
            if self.split_quality:
                ro.rewards[t, :, 1] = r[:, 0]
                ro.rewards[t, :, 2:] = info["quality_terms"]
            else:
                ro.rewards[t, :, 1:] = r
            ro.fake[t] = info["disc_windows"]
            ro.com_speed[t] = np.hypot(info["com_velocity"][:, 0], info["com_velocity"][:, 1])
            ro.double_support[t] = info["foot_contact"].all(axis=1)
            if ro.stance_gap_m is not None:
                ro.stance_gap_m[t] = info["stance_capture_gap_m"]
            ro.turned += int(info["turned"].sum())
            if hindsight:
                awaiting[t], relabel[t], first_step[t] = (info["lead_awaiting"], info["lead_leg_relabel"],
                                                          info["lead_first_step"])
            ro.first_steps += int(np.count_nonzero(info["lead_first_step"]))
            if ro.cut[t].any():
                ids = np.flatnonzero(ro.cut[t])
                ro.final.append((t, ids, info["final_obs"][ids]))
        ro.obs[steps] = self.obs
        if hindsight:
            ended = ro.fell | ro.cut
            col = env.lead_leg_column
            ro.obs[:steps, :, col] = relabel_lead_legs(ro.obs[:steps, :, col], awaiting, relabel, ended)
            ro.relabelled = int(np.count_nonzero(relabel))
            ro.first_step_frames = first_step_runs(awaiting, first_step, ended)
        ro.survival = env.update_curriculum()
        ro.force_max = env.force_max
        ro.unstable_resets = int(env.unstable_resets)
        ro.angle_fall_rate = env.angle_fall_rate.copy()
        ro.sector_force_ceiling = env.sector_force_ceiling()
        ro.collect_s = time.perf_counter() - t0
        return ro

    def get_state(self) -> dict[str, Any]:
        """The checkpoint entries ``env``, ``obs`` and ``action_gen``."""
        return {"env": self.env.get_state(), "obs": self.obs.copy(), "action_gen": self.action_gen.get_state()}

    def set_state(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`get_state`'s entries (``action_gen`` may be missing: old checkpoints)."""
        self.env.set_state(state["env"])
        self.obs = state["obs"].copy()
        if state.get("action_gen") is not None:
            self.action_gen.set_state(state["action_gen"])

    def restart(self) -> None:
        """Fresh episodes for every agent (the curriculum and noise generator carry on)."""
        self.obs = self.env.reset()

    def close(self) -> None:
        self.env.close()
