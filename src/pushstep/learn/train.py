"""Stage-1 pretraining (paper section 3.2): ICCGAN discriminator + multi-critic PPO on the push env.

Reward columns (critic heads): imitation (r_imit + 1) / 2, balance, quality (or, with ``split_quality``, its
three terms); Eq. 1's weights combine their standardised advantages. The env's scenes step on their own
threads; with ``overlap_update`` the next batch is collected (:mod:`pushstep.learn.collector`) in a background
thread while torch updates on this one.

Run: ``python -m pushstep.learn.train --config configs/pretrain.toml --out runs/pretrain [--resume]``.
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
import math
import sys
import time
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pushstep.body.skeleton import HUMANOID_XML
from pushstep.learn.allocator import retain_freed_memory
from pushstep.learn.checkpoint import (CHECKPOINT_NAME, CheckpointClock, load_checkpoint, save_checkpoint,
                                       set_rng_states)
from pushstep.learn.collector import Collector, Rollout
from pushstep.learn.discriminator import Discriminator
from pushstep.learn.envs import DISC_FRAMES, OBS_FRAMES, PushRecoveryEnv
from pushstep.learn.features import TURN_FEATURES, reference_windows, sway_clips
from pushstep.learn.exploration_noise import behaviour_log_prob
from pushstep.learn.mirror import action_mirror, observation_mirror
from pushstep.learn.nets import Actor, MultiCritic
from pushstep.learn.observations import HEADING_FEATURES, LEAD_LEG_FEATURES
from pushstep.learn.ppo import PPOBatch, PPOUpdater, adam, load_adam_state
from pushstep.learn.smoothness import interior_steps, quiet_steps
from pushstep.learn.normalizer import batch_moments
from pushstep.learn.reference_fingerprint import bitwise_digest, reference_change_note, reference_fingerprint
from pushstep.learn.reference_states import (ReferenceStates, clip_heading_reference, clip_lead_legs, clip_states,
                                             reference_states, yaw_of_quat)
from pushstep.learn.rewards import QUALITY_TERMS, gate_imitation
from pushstep.learn.train_config import (RESUME_MAY_CHANGE, TrainConfig, config_to_toml, load_config,
                                        saved_config, slow_bf16_note, with_resumable_keys)
from pushstep.learn.trials import grid, run_trials
from pushstep.learn.widen import (FIRST_LAYER, split_value_head, widen_adam_state, widen_network_state,
                                  widen_window_adam_state, widen_window_state)

COLUMNS = ("imitation", "balance", "quality")
SPLIT_COLUMNS = ("imitation", "balance") + QUALITY_TERMS
"""Columns with ``TrainConfig.split_quality``: r_quality's terms in place of their mean."""


def reward_columns(config: TrainConfig) -> tuple[str, ...]:
    """The reward columns (critic heads) of a run."""
    return SPLIT_COLUMNS if config.split_quality else COLUMNS


def column_weights(config: TrainConfig, samples: int | None = None) -> tuple[float, ...]:
    """Eq. 1's weights per reward column: w_q split over the quality terms by ``env.rewards.quality_shares``
    where they are columns. ``samples``: the run's sample count, for a warm-up of the weights
    (``TrainConfig.reward_weights_warmup``); None: the final weights."""
    w_i, w_g, w_q = config.reward_weights if samples is None else config.weights_at(samples)
    if not config.split_quality:
        return (w_i, w_g, w_q)
    return (w_i, w_g) + tuple(w_q * float(share) for share in config.env.rewards.quality_shares)


def humanoid_digest() -> str:
    """SHA-1 of the humanoid's MJCF: the physics a run trained on, which its config does not say."""
    import hashlib

    return hashlib.sha1(HUMANOID_XML.read_bytes()).hexdigest()


# ----- reference motions ------------------------------------------------------------------------------
def load_reference(config: TrainConfig) -> tuple[np.ndarray, ReferenceStates, str]:
    """(M, 5, F) real windows, the clips' frames as start states, and a description of their source."""
    from importlib import resources

    folder = Path(config.motions_dir) if config.motions_dir else Path(str(resources.files("pushstep"))) / "data" / "motions"
    paths = sorted(folder.glob("*.npz")) if folder.is_dir() else []
    hz = config.env.control_hz
    if paths:
        from pushstep.motion.clip import load_clip

        clips = [load_clip(p) for p in paths]
        refs = [clip_heading_reference(c) for c in clips] if config.env.disc_heading else None
        legs = clip_lead_legs(clips) if config.env.disc_lead_leg else None
        windows = reference_windows([c.qpos for c in clips], [c.fps for c in clips], hz, DISC_FRAMES, refs, legs)
        starts = clip_states(clips, keep_pushed=config.env.reference_pushed_share > 0)
        return windows, starts, f"{len(clips)} clips from {folder}"
    qpos = sway_clips()
    fps = [30.0] * len(qpos)
    refs = [yaw_of_quat(q[0, 3:7]) for q in qpos] if config.env.disc_heading else None
    legs = [0.0] * len(qpos) if config.env.disc_lead_leg else None
    return reference_windows(qpos, fps, hz, DISC_FRAMES, refs, legs), reference_states(qpos, fps, [False] * len(qpos)), \
        f"synthetic sway ({len(qpos)} clips; no *.npz in {folder})"


# ----- the trainer ------------------------------------------------------------------------------------
class Trainer:
    """Owns env, networks, optimisers and counters; :meth:`iteration` runs one collect/update cycle."""

    def __init__(self, config: TrainConfig):
        self.config = cfg = config
        torch.set_num_threads(cfg.torch_threads)
        torch.set_flush_denormal(True)
        retain_freed_memory()
        torch.manual_seed(cfg.seed)
        np.random.seed(cfg.seed)
        self.real, starts, self.reference_source = load_reference(cfg)
        self.columns = reward_columns(cfg)
        self.collector = Collector(PushRecoveryEnv(cfg.env, seed=cfg.seed, reference=starts), cfg.steps_per_iter,
                                   len(self.columns), self.real.shape[1:], cfg.split_quality, noise_seed=cfg.seed + 1)
        self.obs_dim, self.act_dim = self.collector.dims
        self.actor = Actor(self.obs_dim, self.act_dim, cfg.actor)
        self.behaviour = copy.deepcopy(self.actor)
        """The copy of the actor a background collection samples from (the actor itself changes meanwhile)."""
        self._pool = ThreadPoolExecutor(1)
        self.critic = MultiCritic(self.obs_dim, len(self.columns), cfg.critic)
        self.disc = Discriminator(self.real.shape[-1], DISC_FRAMES, cfg.disc)
        self.disc_opt = adam(self.disc.parameters(), cfg.disc_lr)
        self.ppo = PPOUpdater(self.actor, self.critic, column_weights(cfg), cfg.ppo,
                              obs_mirror=observation_mirror(OBS_FRAMES, cfg.env.observe_heading,
                                                                 cfg.env.observe_lead_leg))
        self._future: Future | None = None
        """The background collection's pending batch (``.result()``), if one runs."""
        self.pending: Rollout | None = None
        self._last_done: float | None = None
        self.iteration_count = 0
        self.samples = 0
        self.wall_s = 0.0
        self.history: list[dict[str, float]] = []
        self.lineage: list[dict[str, Any]] = []
        """Runs this one was initialised from (path, samples, wall seconds), oldest first."""

    @property
    def force_max(self) -> float:
        """The curriculum's current maximum push force (the collector's env holds it)."""
        return self.collector.env.force_max

    # -- state ----------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {"actor": self.actor.state_dict(), "critic": self.critic.state_dict(), "disc": self.disc.state_dict(),
                "actor_opt": self.ppo.actor_optimizer.state_dict(), "critic_opt": self.ppo.critic_optimizer.state_dict(),
                "disc_opt": self.disc_opt.state_dict(), **self.collector.get_state(),
                "iteration": self.iteration_count, "samples": self.samples, "wall_s": self.wall_s,
                "history": list(self.history), "config": dataclasses.asdict(self.config),
                "config_toml": config_to_toml(self.config), "obs_dim": self.obs_dim, "act_dim": self.act_dim,
                "reference_source": self.reference_source, "reference_digest": bitwise_digest(self.real),
                "reference_fingerprint": reference_fingerprint(self.real),
                "humanoid_digest": humanoid_digest(),
                "lineage": list(self.lineage),
                "pending": None if self.pending is None else dataclasses.asdict(self.pending)}

    def init_from(self, state: dict[str, Any], source: str) -> None:
        """Warm start: take the networks, their normalisers and optimisers, the sample and wall-time counters
        and the history of another run's checkpoint; the environment, curriculum and RNGs start afresh
        under this run's config. The counters stay cumulative so the policy's totals are honest."""
        state = self._widened(state, source)
        if (state["obs_dim"], state["act_dim"]) != (self.obs_dim, self.act_dim):
            raise ValueError(f"--init-from {source}: observation/action sizes {state['obs_dim']}/{state['act_dim']} "
                             f"differ from this config's {self.obs_dim}/{self.act_dim}")
        try:
            self.actor.load_state_dict(state["actor"])
            self.critic.load_state_dict(state["critic"])
            self.disc.load_state_dict(state["disc"])
        except RuntimeError:
            raise ValueError(f"--init-from {source}: network shapes differ from this config's") from None
        load_adam_state(self.ppo.actor_optimizer, state["actor_opt"])
        load_adam_state(self.ppo.critic_optimizer, state["critic_opt"])
        load_adam_state(self.disc_opt, state["disc_opt"])
        for group in self.disc_opt.param_groups:
            group["lr"] = self.config.disc_lr
        self.samples, self.wall_s = state["samples"], state["wall_s"]
        self.history = list(state["history"])
        self.lineage = list(state.get("lineage", [])) + [
            {"path": source, "samples": state["samples"], "wall_s": state["wall_s"], "config_toml": state["config_toml"],
             "humanoid_digest": state.get("humanoid_digest")}]

    def take_actor_from(self, payload: dict[str, Any], source: str) -> None:
        """After :meth:`init_from`: replace the actor (and its observation normaliser) by a policy file's, with a
        fresh actor optimiser at the checkpoint's adapted learning rate, e.g. a distilled student that keeps the
        checkpoint's critic and discriminator.
        The counters add the samples and hours the policy holds beyond the last run of its lineage (a
        distillation's own: its teacher's are in the checkpoint's lineage already), or all of them if it has none;
        for a snapshot of the checkpoint's own run (same lineage and config), only those beyond the checkpoint."""
        if (payload["obs_dim"], payload["act_dim"]) != (self.obs_dim, self.act_dim):
            raise ValueError(f"--actor-from {source}: observation/action sizes differ from this config's")
        try:
            self.actor.load_state_dict(payload["actor"])
        except RuntimeError:
            raise ValueError(f"--actor-from {source}: actor shape differs from this config's") from None
        # The fresh optimiser keeps the checkpoint's KL-adapted lr: the config's starting lr (1e-4) is ~20x the
        # adapted one and moved a distilled actor by KL 3 in its first update (session 18).
        adapted_lr = self.ppo.actor_lr
        self.ppo.actor_optimizer.load_state_dict(adam(self.ppo.actor_params, adapted_lr).state_dict())
        lineage = payload.get("lineage") or []
        base_samples = lineage[-1]["samples"] if lineage else 0
        base_wall = lineage[-1]["wall_s"] if lineage else 0.0
        own_samples, own_wall = payload["samples"] - base_samples, payload["wall_s"] - base_wall
        if self._same_run_as_checkpoint(payload):  # a snapshot of the checkpoint's run: count only what is beyond it
            checkpoint = self.lineage[-1]
            own_samples = max(0, payload["samples"] - checkpoint["samples"])
            own_wall = max(0.0, payload["wall_s"] - checkpoint["wall_s"])
        self.samples += own_samples
        self.wall_s += own_wall
        self.lineage.append({"path": source, "samples": own_samples, "wall_s": own_wall, "role": "actor taken from",
                             "config_toml": payload.get("distill_config_toml", payload.get("config_toml", ""))})

    def _same_run_as_checkpoint(self, payload: dict[str, Any]) -> bool:
        """Whether a policy file is a snapshot of the run of the checkpoint this trainer was initialised from:
        the same lineage and config."""
        *ancestors, checkpoint = self.lineage
        return ([(e.get("path"), e.get("samples")) for e in payload.get("lineage") or []]
                == [(e.get("path"), e.get("samples")) for e in ancestors]
                and payload.get("config_toml") == checkpoint.get("config_toml"))

    def _widened(self, state: dict[str, Any], source: str) -> dict[str, Any]:
        """``state`` with its actor and critic grown by the features this run appends to the observation and the
        source run did not (the heading features, the preferred leg), and its discriminator grown by the turn
        features, where the source's windows lack them and this run's have them (:mod:`pushstep.learn.widen`)."""
        state = self._disc_widened(self._quality_split(state, source), source)
        src, env = saved_config(state["config"]).env, self.config.env
        added = [(name, size) for name, size, old, new in
                 (("heading", HEADING_FEATURES, src.observe_heading, env.observe_heading),
                  ("preferred leg", LEAD_LEG_FEATURES, src.observe_lead_leg, env.observe_lead_leg)) if new and not old]
        dropped = ((src.observe_heading and not env.observe_heading)
                   or (src.observe_lead_leg and not env.observe_lead_leg))
        in_between = src.observe_lead_leg and env.observe_heading and not src.observe_heading
        new_dim = self.obs_dim
        if not added or dropped or in_between or state["obs_dim"] + sum(size for _, size in added) != new_dim:
            return state  # nothing to add, or a difference the size check reports
        out = dict(state, obs_dim=new_dim)
        for net, opt in (("actor", "actor_opt"), ("critic", "critic_opt")):
            shape = tuple(state[net][FIRST_LAYER].shape)
            out[net] = widen_network_state(state[net], new_dim)
            out[opt] = widen_adam_state(state[opt], shape, new_dim)
        for name, size in added:
            print(f"note: {source} did not observe the {name}; its actor and critic get {size} zero-weight "
                  f"inputs for it", flush=True)
        return out

    def _quality_split(self, state: dict[str, Any], source: str) -> dict[str, Any]:
        """``state`` with its critic's quality head copied to one head per quality term, where the source run had
        one quality head and this one splits it (``split_quality``)."""
        if saved_config(state["config"]).split_quality or not self.config.split_quality:
            return state
        critic, critic_opt = split_value_head(state["critic"], state["critic_opt"], COLUMNS.index("quality"),
                                              len(QUALITY_TERMS))
        print(f"note: {source} had one quality critic head; its {', '.join(QUALITY_TERMS)} heads start as copies "
              f"of it", flush=True)
        return dict(state, critic=critic, critic_opt=critic_opt)

    def _disc_widened(self, state: dict[str, Any], source: str) -> dict[str, Any]:
        """``state`` with its discriminator's frames grown by the features this run's windows append and the
        source's lacked: the turn features (``disc_heading``) and then the preferred leg (``disc_lead_leg``)."""
        src, env = saved_config(state["config"]).env, self.config.env
        flags = (("turn features", TURN_FEATURES, src.disc_heading, env.disc_heading),
                 ("preferred leg", LEAD_LEG_FEATURES, src.disc_lead_leg, env.disc_lead_leg))
        added = [(name, size) for name, size, old, new in flags if new and not old]
        dropped = any(old and not new for _, _, old, new in flags)
        in_between = src.disc_lead_leg and env.disc_heading and not src.disc_heading
        shape = tuple(state["disc"][FIRST_LAYER].shape)
        new_frame = self.real.shape[-1]
        width = sum(size for _, size in added)
        if not added or dropped or in_between or shape[1] + DISC_FRAMES * width != DISC_FRAMES * new_frame:
            return state  # nothing to add, or a difference the shape check reports
        for name, size in added:
            print(f"note: {source}'s discriminator windows had no {name}; it gets {size} zero-weight input(s) per "
                  f"frame for it, normalised by the reference windows' statistics", flush=True)
        disc = widen_window_state(state["disc"], DISC_FRAMES, new_frame)
        # The normaliser's count is that of the whole run, so the new features' statistics would stay at the
        # identity for good: start them at the reference windows' (a turn of 30 deg is then ~3 std off).
        appended = torch.from_numpy(self.real[..., new_frame - width:]).to(torch.float64)  # (M, W, width)
        for key, stat in (("mean", appended.mean(dim=0)), ("var", appended.var(dim=0, correction=0))):
            per_frame = disc[f"input_norm.{key}"].clone().reshape(DISC_FRAMES, new_frame)
            per_frame[:, new_frame - width:] = stat
            disc[f"input_norm.{key}"] = per_frame.reshape(-1)
        return dict(state, disc=disc, disc_opt=widen_window_adam_state(state["disc_opt"], shape, DISC_FRAMES, new_frame))

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.disc.load_state_dict(state["disc"])
        load_adam_state(self.ppo.actor_optimizer, state["actor_opt"])
        load_adam_state(self.ppo.critic_optimizer, state["critic_opt"])
        load_adam_state(self.disc_opt, state["disc_opt"])
        for group in self.disc_opt.param_groups:
            group["lr"] = self.config.disc_lr
        self.collector.set_state({k: state.get(k) for k in ("env", "obs", "action_gen")})
        self.iteration_count, self.samples, self.wall_s = state["iteration"], state["samples"], state["wall_s"]
        self.history = list(state["history"])
        self.lineage = list(state.get("lineage", []))
        self.pending = Rollout(**state["pending"]) if state.get("pending") is not None else None

    # -- one iteration --------------------------------------------------------------------------------
    def _collect(self, policy: Actor) -> Rollout:
        """One batch with ``policy``, now (waits for a background collection first)."""
        self.drain()
        return self.collector.collect(policy)

    def _smoothness_samples(self, ro: Rollout) -> torch.Tensor | None:
        """Flat indices the smoothness loss may draw from (None: the loss is off)."""
        ppo = self.config.ppo
        if ppo.smoothness_weight <= 0:
            return None
        interior = interior_steps(ro.fell | ro.cut)
        if ppo.smoothness_still_speed > 0 and ro.com_speed is not None:
            interior = quiet_steps(interior, ro.com_speed, ro.double_support, ppo.smoothness_still_speed)
        return torch.from_numpy(interior)

    def _learn(self, ro: Rollout) -> dict[str, float]:
        cfg = self.config
        steps, n = ro.fell.shape
        u0 = time.perf_counter()
        rew = ro.rewards.copy()
        obs_t = torch.from_numpy(ro.obs)
        flat_obs = obs_t[:steps].reshape(steps * n, -1)
        moments = batch_moments(flat_obs, self.actor.obs_norm.shape)  # once for both normalisers
        if moments is not None:
            self.actor.obs_norm.merge(*moments)
            self.critic.obs_norm.merge(*moments)
        fake_t = torch.from_numpy(ro.fake.reshape((steps * n,) + self.real.shape[1:]))
        r_imit = self.disc.reward(fake_t)
        gate = cfg.env.rewards
        r_gated = r_imit.reshape(steps, n).numpy()
        if gate.imitation_gate_cap < 1.0 and ro.stance_gap_m is not None:
            r_gated = gate_imitation(r_gated, ro.stance_gap_m, gate.imitation_gate_margin_m, gate.imitation_gate_cap)
        rew[..., 0] = 0.5 * (r_gated + 1.0)
        raw_mean = rew.mean(axis=(0, 1))
        rew[ro.fell] = cfg.fall_reward
        rew_t = torch.from_numpy(rew)
        act_t = torch.from_numpy(ro.actions).reshape(steps * n, -1)
        with torch.no_grad():
            # One normalised batch for values, log-probabilities and the update (the two normalisers merge the
            # same moments, so they normally agree).
            all_obs = obs_t.reshape((steps + 1) * n, -1)
            actor_input = self.actor.normalise(all_obs)
            same = self.critic.obs_norm.same_as(self.actor.obs_norm)
            critic_input = actor_input if same else self.critic.normalise(all_obs)
            values = self.critic.value_denorm(self.critic.forward_normalised(critic_input)).reshape(steps + 1, n, -1)
            at_timeout = torch.zeros_like(rew_t)
            for t, ids, o in ro.final:
                at_timeout[t, torch.from_numpy(ids)] = self.critic.value(torch.from_numpy(o))
            # Old log-probabilities under the current policy and normaliser (with overlap the data is one
            # update old; PPO's clipping then bounds the step from the current policy).
            actor_input = actor_input[: steps * n]
            critic_input = actor_input if same else critic_input[: steps * n]
            noise_scale = None if ro.noise_scale is None else torch.from_numpy(ro.noise_scale.reshape(-1))
            noise_mirror = action_mirror() if cfg.env.quiet_onset_antisymmetric else None
            logp = behaviour_log_prob(self.actor.distribution_normalised(actor_input), act_t, noise_scale,
                                      noise_mirror)
        weights = column_weights(cfg, self.samples)
        self.ppo.reward_weights = torch.tensor(weights, dtype=torch.float32)
        adv, ret = self.ppo.advantages(rew_t, values, torch.from_numpy(ro.fell), torch.from_numpy(ro.cut), at_timeout)
        smooth_pool = self._smoothness_samples(ro)
        first_steps = None
        if cfg.ppo.first_step_bc_weight > 0 and ro.first_step_frames is not None:
            first_steps = torch.from_numpy(np.flatnonzero(ro.first_step_frames.reshape(-1)))
        stats = self.ppo.update(PPOBatch(obs=flat_obs, actions=act_t, logp=logp, advantages=adv.reshape(steps * n, -1),
                                         returns=ret.reshape(steps * n, -1), actor_input=actor_input,
                                         critic_input=critic_input, env_stride=n, interior=smooth_pool,
                                         first_steps=first_steps, noise_scale=noise_scale,
                                         noise_mirror=noise_mirror))
        if smooth_pool is not None:
            stats["smoothness_pool_fraction"] = len(smooth_pool) / (steps * n)
        disc_stats = self._update_disc(fake_t)
        update_s = time.perf_counter() - u0

        self.iteration_count += 1
        self.samples += steps * n
        fall_rate = ro.angle_fall_rate if ro.angle_fall_rate is not None else np.full(1, np.nan)
        ceiling = ro.sector_force_ceiling if ro.sector_force_ceiling is not None else np.full(1, ro.force_max)
        now = time.perf_counter()
        elapsed = now - self._last_done if self._last_done is not None else ro.collect_s + update_s
        self._last_done = now
        self.wall_s += elapsed
        out = {f"reward/{c}": float(raw_mean[k]) for k, c in enumerate(self.columns)}
        if cfg.split_quality:
            out["reward/quality"] = float(raw_mean[2:].mean())
        if cfg.reward_weights_warmup is not None:
            out["reward/weight_imitation"] = weights[0]
        out.update({"reward/total": float((raw_mean * np.asarray(weights, np.float32)).sum()),
                    "episode/fall_rate_per_step": float(ro.fell.mean()),
                    "episode/turned_out_per_step": ro.turned / ro.fell.size,
                    "episode/lead_first_steps": float(ro.first_steps),
                    "episode/lead_leg_relabelled": float(ro.relabelled),
                    "episode/unstable_resets": float(ro.unstable_resets), "curriculum/force_max_N": ro.force_max,
                    "curriculum/angle_fall_rate_max": float(np.max(fall_rate)),
                    "curriculum/angle_fall_rate_mean": float(np.mean(fall_rate)),
                    "curriculum/sector_ceiling_min_N": float(np.min(ceiling)),
                    "curriculum/survival": ro.survival, "perf/samples_per_s": steps * n / elapsed,
                    "perf/physics_fraction": ro.physics_s / elapsed, "perf/update_fraction": update_s / elapsed,
                    "perf/collect_fraction": ro.collect_s / elapsed, "ppo/std": self._mean_std()})
        out.update({f"ppo/{k}": v for k, v in stats.items() if not k.startswith("value_loss_")})
        out.update({f"disc/{k}": v for k, v in disc_stats.items()})
        # Share of policy windows whose r_imit is clamped at -1: there the imitation term gives no gradient.
        out["disc/fake_saturated_fraction"] = float((r_imit <= -0.99).float().mean())
        if ro.stance_gap_m is not None:  # share of steps standing with the capture point out (the gate's domain)
            out["episode/stance_out_fraction"] = float((ro.stance_gap_m > gate.imitation_gate_margin_m).mean())
        return out

    def iteration(self) -> dict[str, float]:
        """Collect one batch and update on it. With ``overlap_update`` the next batch is collected (with the
        policy before this update) in a background thread while the networks update: physics and torch
        then run at the same time on the two cores."""
        if not self.config.overlap_update:
            return self._learn(self._collect(self.actor))
        self.drain()
        if self.pending is None:
            self._last_done = None
            self.pending = self.collector.collect(self.actor)
        rollout, self.pending = self.pending, None
        self.behaviour.load_state_dict(self.actor.state_dict())
        self._future = self._pool.submit(self.collector.collect, self.behaviour)
        return self._learn(rollout)

    def drain(self) -> None:
        """Wait for a background collection, keeping its batch as ``pending`` (for a checkpoint)."""
        if self._future is not None:
            self.pending, self._future = self._future.result(), None

    def close(self) -> None:
        self.drain()
        self._pool.shutdown()
        self.collector.close()

    @torch.no_grad()
    def _mean_std(self) -> float:
        return float(self.actor.log_std(torch.zeros(1, self.config.actor.hidden[-1])).exp().mean())

    def _update_disc(self, fake: torch.Tensor) -> dict[str, float]:
        cfg = self.config
        real_all = torch.from_numpy(self.real)
        totals: dict[str, float] = {}
        for _ in range(cfg.disc_updates_per_iter):
            real = real_all[torch.randint(len(real_all), (cfg.disc_minibatch,))]
            fk = fake[torch.randint(len(fake), (cfg.disc_minibatch,))]
            self.disc.update_normalizer(real, fk)
            loss, stats = self.disc.loss(real, fk)
            self.disc_opt.zero_grad(set_to_none=True)
            loss.backward()
            self.disc_opt.step()
            for k, v in stats.items():
                totals[k] = totals.get(k, 0.0) + v / cfg.disc_updates_per_iter
        return totals

    def policy_fn(self, deterministic: bool = True):
        def act(obs: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                dist = self.actor.distribution(torch.from_numpy(obs))
                return (dist.mean if deterministic else dist.sample()).numpy()
        return act

    def probe(self) -> dict[str, float]:
        cfg = self.config
        angles, forces, durations = grid(cfg.probe_angles_deg, cfg.probe_forces_N, (cfg.probe_duration_s,))
        res = run_trials(self.policy_fn(), angles, forces, durations, cfg.env, seconds=4.0, seed=cfg.seed)
        return probe_scalars(angles, res.force_N, res.success, res.heading_dev_deg, res.foot_sliding_cm,
                             cfg.probe_forces_N)


def probe_scalars(angles_deg: np.ndarray, forces_N: np.ndarray, success: np.ndarray, heading_dev_deg: np.ndarray,
                  foot_sliding_cm: np.ndarray, probe_forces_N: tuple[float, ...]) -> dict[str, float]:
    """TensorBoard scalars of the probe set's trials (mean actions, no start noise). Its pushes straight behind and
    in front start from the left-right symmetric stance, so their success is ``eval pretrain``'s
    ``symmetric_start_success`` at the probe's forces: ``probe/symmetric_start_success``, where the probe has them."""
    success = np.asarray(success, dtype=float)
    out = {"probe/success_rate": float(success.mean())}
    for f in probe_forces_N:
        out[f"probe/success_{f:g}N"] = float(success[np.asarray(forces_N) == f].mean())
    on_line = np.isin(np.mod(np.asarray(angles_deg, dtype=float), 360.0), (0.0, 180.0))
    if on_line.any():
        out["probe/symmetric_start_success"] = float(success[on_line].mean())
    out["probe/heading_dev_deg"] = float(np.mean(heading_dev_deg))
    out["probe/foot_sliding_cm"] = float(np.mean(foot_sliding_cm))
    return out


def policy_payload(trainer: Trainer) -> dict[str, Any]:
    """What evaluation needs to rebuild the actor: its state, sizes and config."""
    return {"actor": trainer.actor.state_dict(), "actor_config": dataclasses.asdict(trainer.config.actor),
            "obs_dim": trainer.obs_dim, "act_dim": trainer.act_dim, "samples": trainer.samples,
            "wall_s": trainer.wall_s, "env_config": dataclasses.asdict(trainer.config.env),
            "config_toml": config_to_toml(trainer.config), "humanoid_digest": humanoid_digest(),
            "lineage": [{k: v for k, v in run.items() if k != "config_toml"} for run in trainer.lineage]}


def train_pretrain(config: TrainConfig, out_dir: str | Path, resume: bool = False,
                   stop_after_iterations: int | None = None, progress: bool = True,
                   init_from: str | Path | None = None, actor_from: str | Path | None = None) -> dict[str, Any]:
    """Train (or continue) a run in ``out_dir``; returns the final summary. ``stop_after_iterations`` ends the
    process early as if killed right after a checkpoint (for tests). ``init_from``: a checkpoint of another
    run whose networks start this new run (ignored when resuming an existing checkpoint of this run)."""
    from torch.utils.tensorboard import SummaryWriter
    from tqdm import tqdm
    rewards = config.env.rewards
    if rewards.heading_progress_weight > 0 and abs(rewards.discount - config.ppo.gamma) > 1e-12:
        raise ValueError(f"env.rewards.discount ({rewards.discount}) must equal ppo.gamma ({config.ppo.gamma}) when "
                         "env.rewards.heading_progress_weight shapes r_heading")

    from pushstep.io.atomic import atomic_write, write_json

    note = slow_bf16_note(config)
    if note:
        print(note, flush=True)

    out = Path(out_dir)
    ckpt_path = out / CHECKPOINT_NAME
    if ckpt_path.exists() and not resume:
        raise ValueError(f"{ckpt_path} exists: pass --resume to continue it, or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    trainer = Trainer(config)
    if resume and ckpt_path.exists():
        state = load_checkpoint(ckpt_path)
        saved = saved_config(state["config"])
        if with_resumable_keys(saved, config) != config:
            raise ValueError(f"config differs from {ckpt_path}'s beyond {', '.join(RESUME_MAY_CHANGE)}; "
                             f"its config is in {out / 'config.toml'}")
        trainer.load_state_dict(state)
        set_rng_states(state["rng"])
        note = reference_change_note(state, trainer.real, trainer.reference_source)
        if note:
            print(note, flush=True)
        if state.get("humanoid_digest") != humanoid_digest():
            print("note: the humanoid model (body/humanoid.xml) changed since the checkpoint (or predates this "
                  "check); the run continues on the new one", flush=True)
        print(f"resuming from {ckpt_path} (iteration {trainer.iteration_count}, {trainer.samples} samples)", flush=True)
    else:
        if resume:
            print(f"no checkpoint in {out}; starting a new run", flush=True)
        if actor_from is not None and init_from is None:
            raise ValueError("--actor-from needs --init-from (the checkpoint whose critic and discriminator it joins)")
        if init_from is not None:
            trainer.init_from(load_checkpoint(init_from), str(init_from))
            if actor_from is not None:
                trainer.take_actor_from(load_checkpoint(actor_from), str(actor_from))
            print(f"initialised from {init_from}{f' with the actor of {actor_from}' if actor_from else ''} "
                  f"({trainer.samples} samples)", flush=True)
    atomic_write(out / "config.toml", lambda tmp: Path(tmp).write_text(config_to_toml(config)))
    writer = SummaryWriter(str(out / "tb"), purge_step=trainer.samples if trainer.samples else None)
    if trainer.iteration_count == 0:
        writer.add_text("reference_motions", trainer.reference_source)
    print(f"reference motions: {trainer.reference_source}", flush=True)

    def checkpoint() -> None:
        trainer.drain()
        save_checkpoint(ckpt_path, trainer.state_dict())
        save_checkpoint(out / "policy.pt", policy_payload(trainer))
        write_json(out / "history.json", trainer.history)

    bar = tqdm(total=config.total_samples, initial=trainer.samples, unit="sample", unit_scale=True,
               disable=not progress, dynamic_ncols=True, mininterval=5.0)
    clock = CheckpointClock(config.checkpoint_minutes, checkpoint, stop_after_iterations)
    try:
        while trainer.samples < config.total_samples:
            stats = trainer.iteration()
            if trainer.iteration_count % config.probe_every_iters == 0:
                stats.update(trainer.probe())  # its time counts in the next iteration's wall time
            stats["samples"] = trainer.samples
            stats["wall_h"] = trainer.wall_s / 3600.0
            for key, value in stats.items():
                if isinstance(value, float) and math.isfinite(value):
                    writer.add_scalar(key, value, trainer.samples)
            if "probe/success_rate" in stats:
                trainer.history.append({k: stats[k] for k in ("samples", "wall_h", "probe/success_rate",
                                                              "curriculum/force_max_N", "reward/total")})
                bar.write(f"iter {trainer.iteration_count} samples {trainer.samples} probe success "
                          f"{stats['probe/success_rate']:.3f} F_max {trainer.force_max:g} N")
            bar.update(config.samples_per_iter)
            bar.set_postfix(sps=f"{stats['perf/samples_per_s']:.0f}", F=f"{trainer.force_max:g}",
                            r=f"{stats['reward/total']:.3f}", refresh=False)
            if clock.tick():
                break
        checkpoint()
    finally:
        bar.close()
        writer.close()
        trainer.close()
    return {"iterations": trainer.iteration_count, "samples": trainer.samples, "wall_s": trainer.wall_s,
            "history": trainer.history}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pushstep.learn.train", description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=None)
    parser.add_argument("--out", required=True)
    parser.add_argument("--resume", action="store_true")
    args = parser.parse_args(argv)
    try:
        train_pretrain(load_config(args.config), args.out, resume=args.resume)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
