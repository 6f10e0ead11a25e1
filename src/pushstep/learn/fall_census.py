"""Where a policy falls in its own training env: pushed episodes at a fixed curriculum F_max, split by push
force, impulse and direction, start kind, wall and start turn.

TensorBoard's ``curriculum/survival`` pools every pushed episode of the current F_max, so a plateau of the
curriculum says only that the pool stays below its threshold. The census runs the training env as training
does (actions sampled from the policy's Gaussian, reference-state and turned starts, walls, the push
distribution of that F_max) with F_max held, and splits the finished episodes' outcomes, so that the force
or impulse at which survival breaks off shows directly. A push of impulse J moves the capture point of a
standing 72 kg body by about J / m * sqrt(h / g) (0.3 m for 70 N s): beyond the foot, where only a step saves it.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from pushstep.learn.envs import EnvConfig, PushRecoveryEnv
from pushstep.learn.inference import FrozenActor
from pushstep.learn.nets import Actor
from pushstep.learn.reference_states import ReferenceStates

DEFAULT_FORCE_EDGES_N = (0.0, 20.0, 40.0, 60.0, 80.0, 100.0, 150.0, 200.0, 250.0)
DEFAULT_IMPULSE_EDGES_NS = (0.0, 20.0, 40.0, 60.0, 80.0, 100.0, 150.0, 200.0, 350.0)


def binned_fall_rates(values: np.ndarray, fell: np.ndarray, edges) -> list[dict]:
    """Per bin ``[edges[k], edges[k + 1])`` of ``values`` (E,): the episodes in it and the share of them
    that ``fell`` (E,) (None for an empty bin). Values outside the edges are left out."""
    values, fell, edges = np.asarray(values, float), np.asarray(fell, bool), np.asarray(edges, float)
    if values.shape != fell.shape:
        raise ValueError(f"binned_fall_rates: values {values.shape} and fell {fell.shape} differ in shape")
    if edges.ndim != 1 or len(edges) < 2 or not np.all(np.diff(edges) > 0):
        raise ValueError(f"binned_fall_rates: edges must increase, got {edges.tolist()}")
    bins = np.digitize(values, edges) - 1
    inside = (bins >= 0) & (bins < len(edges) - 1)
    count = np.bincount(bins[inside], minlength=len(edges) - 1)
    falls = np.bincount(bins[inside], weights=fell[inside], minlength=len(edges) - 1)
    return [{"low": float(edges[k]), "high": float(edges[k + 1]), "episodes": int(count[k]),
             "fall_rate": float(falls[k] / count[k]) if count[k] else None} for k in range(len(edges) - 1)]


def sector_fall_rates(angle_deg: np.ndarray, fell: np.ndarray, sectors: int = 8) -> list[dict]:
    """Fall rate per push-direction sector of width 360 / ``sectors`` centred on 0, 360 / sectors, ...
    degrees (0 = a push from behind, toward the agent's front)."""
    width = 360.0 / sectors
    shifted = (np.asarray(angle_deg, float) + width / 2.0) % 360.0
    rows = binned_fall_rates(shifted, fell, np.arange(sectors + 1) * width)
    return [{"centre_deg": k * width, "episodes": r["episodes"], "fall_rate": r["fall_rate"]}
            for k, r in enumerate(rows)]


def fall_census(actor: Actor, env_config: EnvConfig, force_max_N: float, episodes: int = 800, seed: int = 0,
                reference: ReferenceStates | None = None, force_edges=DEFAULT_FORCE_EDGES_N,
                impulse_edges=DEFAULT_IMPULSE_EDGES_NS) -> dict:
    """Run ``env_config``'s training env with ``actor``'s sampled actions, F_max held at ``force_max_N``,
    until ``episodes`` episodes have ended; tabulate their falls. ``reference`` holds the start states of
    reference-state initialisation (None: only neutral starts, whatever the config's probability)."""
    if not (np.isfinite(force_max_N) and force_max_N > 0):
        raise ValueError(f"force_max_N must be positive, got {force_max_N}")
    if not (isinstance(episodes, int) and episodes > 0):
        raise ValueError(f"episodes must be a positive integer, got {episodes}")
    if reference is None:
        env_config = replace(env_config, reference_start_probability=0.0)
    # the push distribution of F_max comes from the curriculum's progress: keep its start, hold F_max there
    env = PushRecoveryEnv(replace(env_config, curriculum_episodes=2**62), seed=seed, reference=reference)
    env.force_max = float(force_max_N)
    frozen = FrozenActor(actor)
    noise = torch.Generator().manual_seed(seed + 1)
    rows: list[tuple] = []
    try:
        obs = env.reset()
        while len(rows) < episodes:
            status = env.push_status()
            duration = np.concatenate([part.sim.pushes.duration_s for part in env.parts])
            started = (env.from_reference.copy(), env.wall_on.copy(), np.rad2deg(env.start_turn),
                       env.push_force.copy(), status["angle_deg"] % 360.0, env.push_force * duration)
            mean, std = frozen.mean_and_std(torch.from_numpy(obs))
            obs, _, terminated, truncated, _ = env.step((mean + std * torch.randn(mean.shape, generator=noise)).numpy())
            for i in np.flatnonzero(terminated | truncated):
                rows.append(tuple(column[i] for column in started) + (bool(terminated[i]),))
    finally:
        env.close()
    reference_start, wall, start_turn, force, angle, impulse, fell = (np.array(c) for c in zip(*rows[:episodes]))
    neutral = ~reference_start.astype(bool)
    pushed = neutral & (force > 0)

    def rate(mask: np.ndarray) -> dict:
        return {"episodes": int(mask.sum()), "fall_rate": float(fell[mask].mean()) if mask.any() else None}

    return {"force_max_N": float(force_max_N), "episodes": len(fell), "fall_rate": float(fell.mean()),
            "reference_starts": rate(~neutral), "neutral_unpushed": rate(neutral & (force == 0)),
            "neutral_pushed": rate(pushed), "pushed_wall": rate(pushed & wall.astype(bool)),
            "pushed_no_wall": rate(pushed & ~wall.astype(bool)),
            "pushed_start_turn_ge_10deg": rate(pushed & (start_turn >= 10.0)),
            "pushed_by_force_N": binned_fall_rates(force[pushed], fell[pushed], force_edges),
            "pushed_by_impulse_Ns": binned_fall_rates(impulse[pushed], fell[pushed], impulse_edges),
            "pushed_by_angle": sector_fall_rates(angle[pushed], fell[pushed])}
