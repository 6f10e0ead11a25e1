"""Does a policy face back to where it started? Unpushed standing agents are told they have turned.

A push that turns the agent leaves it at a new heading; r_heading rewards turning back, the imitation term
rewards it only if the reference motions turn. This probe isolates the second half of a recovery: each agent
starts in the quiet stance with its start heading (the reference of r_heading, also in its observation) moved
by ``-offset``, so that it stands ``offset`` degrees off it, and is given ``seconds`` without a push. It
reports how much of the offset each agent undid, whether it fell, and how often its feet left the ground.

:func:`mid_turn_trials` starts agents from frames of the turning reference clips instead (reference state
initialisation, as in training, where such an episode's start heading is the heading the clip turns to) and
measures how much of the turn still ahead of them they complete.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from pushstep.learn.envs import EnvConfig, PushRecoveryEnv
from pushstep.learn.reference_states import clip_states
from pushstep.learn.rewards import wrap_angle
from pushstep.learn.trials import Policy

DEFAULT_OFFSETS_DEG = (-90.0, -60.0, -30.0, 30.0, 60.0, 90.0)


def turn_back_trials(policy: Policy, offsets_deg: Sequence[float] = DEFAULT_OFFSETS_DEG,
                     env_config: EnvConfig | None = None, seconds: float = 6.0, seed: int = 0) -> dict:
    """One agent per offset (degrees, + = the agent stands turned left of its start heading)."""
    offsets = np.asarray(list(offsets_deg), dtype=float)
    if offsets.size == 0 or not np.all(np.isfinite(offsets)) or np.any(np.abs(offsets) >= 180.0):
        raise ValueError(f"offsets_deg: finite degrees in (-180, 180) needed, got {list(offsets_deg)}")
    if not (math.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds must be positive, got {seconds}")
    n = len(offsets)
    base = env_config or EnvConfig()
    cfg = replace(base, n_envs=n, n_scenes=2 if n % 2 == 0 else 1, episode_s=seconds + 1.0,
                  reference_start_probability=0.0, heading_limit_deg=0.0, observe_heading=True)
    env = PushRecoveryEnv(cfg, seed=seed, auto_reset=False)
    none = {"angle": np.zeros(n), "force": np.zeros(n), "duration": np.zeros(n), "onset": np.ones(n),
            "wall": np.zeros(n, bool)}
    try:
        env.reset(none, noise=False)
        env.heading0[:] = env.state["heading"] - np.radians(offsets)
        obs = env.observe()
        steps = int(round(seconds * cfg.control_hz))
        alive = np.ones(n, dtype=bool)
        contact = env.state["foot_contact"].copy()
        lift_offs = np.zeros(n, dtype=int)
        signed = np.radians(offsets)
        track = np.zeros((steps, n))
        for t in range(steps):
            actions = np.asarray(policy(obs), dtype=float)
            actions[~alive] = 0.0
            obs, _, _, _, info = env.step(actions)
            alive &= ~info["fallen"]
            now = env.state["foot_contact"]
            lift_offs += np.sum(contact & ~now, axis=1) * alive
            contact = now.copy()
            turn = wrap_angle(env.state["heading"] - env.heading0)
            signed = np.where(alive, turn, signed)
            track[t] = np.degrees(signed)
    finally:
        env.close()
    final = np.degrees(signed)
    undone = 1.0 - final / offsets   # 1: back at the start heading; 0: stayed; < 0: turned further away
    return {
        "offsets_deg": offsets.tolist(),
        "final_deg": final.tolist(),
        "undone_fraction": undone.tolist(),
        "mean_undone_fraction": float(undone.mean()),
        "fell": (~alive).tolist(),
        "foot_lift_offs": lift_offs.tolist(),
        "seconds": float(seconds),
        "heading_deg_every_second": track[int(cfg.control_hz) - 1::int(cfg.control_hz)].round(2).tolist(),
    }


def mid_turn_trials(policy: Policy, env_config: EnvConfig | None = None, seconds: float = 6.0, seed: int = 0,
                    agents: int = 16, motions_dir=None) -> dict:
    """``agents`` unpushed agents started from random frames of the turning clips of the dataset."""
    from pushstep.motion.synth import load_dataset

    if not (math.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds must be positive, got {seconds}")
    if agents < 1:
        raise ValueError(f"agents must be positive, got {agents}")
    clips = [c for c in load_dataset(motions_dir) if c.meta.extra.get("kind") == "turn"]
    if not clips:
        raise ValueError("mid_turn: the reference motions have no turning clips")
    base = env_config or EnvConfig()
    cfg = replace(base, n_envs=agents, n_scenes=2 if agents % 2 == 0 else 1, episode_s=seconds + 1.0,
                  reference_start_probability=1.0, reference_turn_share=0.0, no_push_probability=1.0,
                  heading_offset_probability=0.0, heading_limit_deg=0.0, joint_noise_rad=0.0, observe_heading=True)
    env = PushRecoveryEnv(cfg, seed=seed, reference=clip_states(clips), auto_reset=False)
    try:
        obs = env.reset()
        start = wrap_angle(env.state["heading"] - env.heading0)
        alive = np.ones(agents, dtype=bool)
        for _ in range(int(round(seconds * cfg.control_hz))):
            actions = np.asarray(policy(obs), dtype=float)
            actions[~alive] = 0.0
            obs, _, _, _, info = env.step(actions)
            alive &= ~info["fallen"]
        final = wrap_angle(env.state["heading"] - env.heading0)
    finally:
        env.close()
    ahead = np.abs(start) > np.radians(5.0)   # frames with a turn still to make
    done = 1.0 - np.abs(final[ahead & alive]).sum() / max(np.abs(start[ahead & alive]).sum(), 1e-9)
    return {
        "start_deg": np.degrees(start).tolist(),
        "final_deg": np.degrees(final).tolist(),
        "fell": (~alive).tolist(),
        "completed_fraction": float(done) if (ahead & alive).any() else None,
        "seconds": float(seconds),
    }
