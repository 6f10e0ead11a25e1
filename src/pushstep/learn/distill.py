"""Mirror distillation: one actor that answers pushes from either side as a teacher does on its better side.

Why (session 17, the shipped 221.2M policy pi on the Table-1 grid, seeds 41-46): the policy is lopsided. Pushes
from its right half (180-360 deg) turn it 48-56 deg on average, from its left half 17-27 deg. Its mirror image
``M_a pi(M_s s)`` (:mod:`pushstep.learn.mirror`) turns 21-29 deg on the right half. Acting as pi on left pushes
and as its mirror image on right pushes gives heading 19-26 deg against 31-40, with ``success_rate_le_200N``
0.969-1.0 against 0.938-0.984. That composite needs the side of the push, which no observation holds, so it is
the teacher of DAgger (Ross, Gordon and Bagnell 2011): a student of the teacher's shape, started as a copy of pi,
is rolled out (its mean action plus noise), every state it visits is labelled with the teacher's mean action for
that episode's push side, and it regresses onto the aggregated labels. Before a push begins every episode is
labelled with pi itself: no one can tell the side of a push that has not come.

``pushstep train distill --teacher P --out RUN_DIR [--config F] [--resume]`` runs it; the run folder has the same
``policy.pt`` / ``history.json`` as a training run, so ``pushstep train ship`` and ``eval pretrain`` take it.
A resume restores the student, its optimiser, the counters, the env and every RNG, but not the label buffer
(hundreds of MB): it refills from the student's rollouts.
"""
from __future__ import annotations

import dataclasses
import json
import math
import time
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from pushstep.learn.checkpoint import (CHECKPOINT_NAME, CheckpointClock, load_checkpoint, save_checkpoint,
                                       set_rng_states)
from pushstep.learn.envs import OBS_FRAMES, PushRecoveryEnv
from pushstep.learn.mirror import SignedPermutation, action_mirror, observation_mirror
from pushstep.learn.nets import Actor
from pushstep.learn.ppo import adam, load_adam_state
from pushstep.learn.trials import grid, run_trials

Half = Literal["left", "right"]


@dataclass(frozen=True)
class DistillConfig:
    """Everything a distillation run uses besides the teacher (saved with the run as ``distill.toml``)."""

    mirrored_half: Half = "right"
    """Push directions answered by the teacher's mirror image: "right" = angles in (180, 360) deg from the body's
    heading at the episode's start (where the shipped policy turns most), "left" = (0, 180)."""
    min_lateral_share: float = 0.0
    """Mirror only pushes whose sideways share |sin(angle - start heading)| is at least this: 0.5 leaves the
    pushes within 30 deg of straight ahead or behind to the policy itself. Where the mirror takes over, the
    labels jump from the policy's answer to its mirror's (which foot steps, say); the student cannot tell the side
    of a push from ahead or behind early enough, and the 6.86M student of ``mirrored_half`` alone lost most at
    180, 202.5 and 337.5 deg (0.78 / 0.79 / 0.70 survival over all forces, the policy 0.99 / 0.99 / 0.87)."""
    total_samples: int = 8_000_000
    """Student rollout samples of this run (the policy file adds the teacher's to them)."""
    steps_per_iter: int = 64
    """Control steps per iteration (x the teacher's ``n_envs`` agents)."""
    teacher_rollout_samples: int = 1_000_000
    """DAgger's mixing: an episode is rolled out by the teacher with a probability falling linearly from 1 to 0
    over this many samples, then always by the student."""
    rollout_noise_std: float = 0.05
    """Gaussian noise on the executed actions (normalised units), so the labels cover the states around the
    deterministic trajectories (the teacher trained with std 0.07)."""
    buffer_samples: int = 262_144
    """Labelled samples kept (the newest); 1 GB of observations."""
    min_buffer_samples: int = 65_536
    """No regression until the buffer holds this many samples (16 iterations), so that the first steps, and
    those after a resume, do not fit a handful of episodes."""
    minibatch_size: int = 1024
    """Samples per regression step."""
    updates_per_iter: int = 16
    """Regression steps per iteration."""
    lr: float = 1e-4
    """Adam step size of the student."""
    max_grad_norm: float = 1.0
    """Gradient-norm clip of each step."""
    probe_every_iters: int = 25
    """Iterations between probes: the trainer's probe set and the Table-1 grid on ``probe_seed``."""
    probe_seed: int = 1000
    """Seed of the Table-1 probe (kept apart from the evaluation seeds 41+)."""
    checkpoint_minutes: float = 5.0
    """Minutes between checkpoints."""
    seed: int = 0
    """Seed of env, rollouts and minibatches."""
    torch_threads: int = 1
    """Torch threads (the physics has the other core)."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_lateral_share < 1.0:
            raise ValueError(f"distill: min_lateral_share must be in [0, 1), got {self.min_lateral_share}")
        if self.mirrored_half not in ("left", "right"):
            raise ValueError(f"distill: mirrored_half must be 'left' or 'right', got {self.mirrored_half!r}")
        for name in ("total_samples", "steps_per_iter", "buffer_samples", "minibatch_size", "updates_per_iter",
                     "probe_every_iters", "torch_threads"):
            if getattr(self, name) <= 0:
                raise ValueError(f"distill: {name} must be positive")
        for name in ("rollout_noise_std", "teacher_rollout_samples"):
            if getattr(self, name) < 0:
                raise ValueError(f"distill: {name} must be non-negative")
        if not (self.lr > 0 and self.max_grad_norm > 0 and self.checkpoint_minutes > 0):
            raise ValueError("distill: lr, max_grad_norm and checkpoint_minutes must be positive")


RESUME_MAY_CHANGE = ("total_samples", "lr", "updates_per_iter", "minibatch_size", "min_buffer_samples",
                     "checkpoint_minutes", "probe_every_iters")
"""Keys a resume may change; the others define the run."""


def load_distill_config(path: str | Path | None) -> DistillConfig:
    """A TOML distill config (missing keys keep their defaults; unknown keys are an error)."""
    from pushstep.learn.train_config import read_toml

    if path is None:
        return DistillConfig()
    values = read_toml(path)
    unknown = set(values) - {f.name for f in dataclasses.fields(DistillConfig)}
    if unknown:
        raise ValueError(f"config: {path}: unknown keys {sorted(unknown)}")
    return DistillConfig(**values)


def mirrored_pushes(angle_deg: np.ndarray, start_heading: np.ndarray, started: np.ndarray, half: Half,
                    min_lateral_share: float = 0.0) -> np.ndarray:
    """(N,) bool: the push (world direction ``angle_deg``) has begun and comes from ``half`` of the body as it
    stood at the episode's start (yaw ``start_heading``, radians), with a sideways share |sin| of at least
    ``min_lateral_share``. Pushes straight from the front or back (sine 0) are in neither half."""
    side = np.sin(np.deg2rad(angle_deg) - start_heading)
    limit = max(min_lateral_share, 1e-9)
    return started & (side <= -limit if half == "right" else side >= limit)


class MirrorTeacher:
    """Mean actions of ``actor`` where a row is not mirrored, of its mirror image ``M_a actor(M_s s)`` where it is."""

    def __init__(self, actor: Actor, obs_mirror: SignedPermutation, act_mirror: SignedPermutation):
        self.actor, self.obs_mirror, self.act_mirror = actor, obs_mirror, act_mirror

    @torch.no_grad()
    def _mean(self, obs: np.ndarray) -> np.ndarray:
        return self.actor.distribution(torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32))).mean.numpy()

    def __call__(self, obs: np.ndarray, mirrored: np.ndarray) -> np.ndarray:
        out = self._mean(obs)
        if mirrored.any():
            out[mirrored] = self.act_mirror(self._mean(self.obs_mirror(obs[mirrored])))
        return out


def fp32_actor(payload_actor: dict, obs_dim: int, act_dim: int, actor_config) -> Actor:
    """An actor with the saved weights whose products all run in float32 (bfloat16 only pays on AVX512-BF16)."""
    cfg = replace(actor_config, bf16_input_layer=False, bf16_hidden_layers=False)
    actor = Actor(obs_dim, act_dim, cfg)
    actor.load_state_dict(payload_actor)
    return actor


class Distiller:
    """Teacher, student, env, label buffer and counters; :meth:`iteration` runs one collect/regress cycle."""

    def __init__(self, config: DistillConfig, teacher_path: str | Path):
        from pushstep.experiments.pretrain_eval import load_policy
        from pushstep.learn.train import load_reference
        from pushstep.learn.train_config import TrainConfig, config_from_dict

        self.config = cfg = config
        torch.set_num_threads(cfg.torch_threads)
        torch.set_flush_denormal(True)
        torch.manual_seed(cfg.seed)
        self.rng = np.random.default_rng(cfg.seed)
        actor, self.env_config, payload = load_policy(teacher_path)
        self.teacher_path = str(teacher_path)
        self.teacher_payload = {k: v for k, v in payload.items() if k != "actor"}
        self.train_config = (config_from_dict(tomllib.loads(payload["config_toml"])) if "config_toml" in payload
                             else TrainConfig(env=self.env_config))
        obs_dim, act_dim = payload["obs_dim"], payload["act_dim"]
        teacher = fp32_actor(actor.state_dict(), obs_dim, act_dim, actor.config)
        teacher.eval()
        self.teacher = MirrorTeacher(teacher, observation_mirror(OBS_FRAMES, self.env_config.observe_heading,
                                                                      self.env_config.observe_lead_leg),
                                     action_mirror())
        self.student = fp32_actor(actor.state_dict(), obs_dim, act_dim, actor.config)
        self.params = [p for name, p in self.student.named_parameters() if not name.startswith("log_std")]
        self.optimizer = adam(self.params, cfg.lr)
        _, starts, _ = load_reference(replace(self.train_config, env=self.env_config))
        self.env = PushRecoveryEnv(self.env_config, seed=cfg.seed, reference=starts)
        self.env.force_max = self.env_config.curriculum_final_N  # the teacher trained to the end of its curriculum
        self.obs = self.env.reset()
        n = self.env.n
        self.start_heading = self.env.state["heading"].copy()
        self.teacher_rolls = np.ones(n, dtype=bool)
        self.buffer_obs = np.zeros((cfg.buffer_samples, obs_dim), dtype=np.float32)
        self.buffer_labels = np.zeros((cfg.buffer_samples, act_dim), dtype=np.float32)
        self.buffer_size = 0
        self.buffer_next = 0
        self.samples = 0
        self.wall_s = 0.0
        self.iteration_count = 0
        self.history: list[dict[str, Any]] = []

    # ----- collection --------------------------------------------------------------------------------
    def teacher_share(self) -> float:
        """DAgger's beta: the probability that a new episode is rolled out by the teacher."""
        span = self.config.teacher_rollout_samples
        return 0.0 if span == 0 else max(0.0, 1.0 - self.samples / span)

    @torch.no_grad()
    def _student_mean(self, obs: np.ndarray) -> np.ndarray:
        return self.student.distribution(torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32))).mean.numpy()

    def _collect(self) -> dict[str, float]:
        cfg, env = self.config, self.env
        steps, n = cfg.steps_per_iter, env.n
        obs_rows, label_rows, mirrored_share, falls = [], [], 0.0, 0
        for _ in range(steps):
            push = env.push_status()
            mirrored = mirrored_pushes(push["angle_deg"], self.start_heading, push["started"], cfg.mirrored_half,
                                       cfg.min_lateral_share)
            labels = self.teacher(self.obs, mirrored)
            executed = np.where(self.teacher_rolls[:, None], labels, self._student_mean(self.obs))
            executed = executed + cfg.rollout_noise_std * self.rng.standard_normal(executed.shape)
            obs_rows.append(self.obs.astype(np.float32))
            label_rows.append(labels.astype(np.float32))
            mirrored_share += mirrored.mean() / steps
            self.obs, _, terminated, truncated, info = env.step(executed)
            done = terminated | truncated
            falls += int(info["fallen"].sum())
            if done.any():
                ids = np.flatnonzero(done)
                self.start_heading[ids] = env.state["heading"][ids]
                self.teacher_rolls[ids] = self.rng.random(len(ids)) < self.teacher_share()
        self._store(np.concatenate(obs_rows), np.concatenate(label_rows))
        self.samples += steps * n
        return {"distill/mirrored_share": float(mirrored_share), "distill/falls_per_1k_steps": 1000.0 * falls / (steps * n),
                "distill/teacher_share": self.teacher_share()}

    def _store(self, obs: np.ndarray, labels: np.ndarray) -> None:
        size = self.config.buffer_samples
        obs, labels = obs[-size:], labels[-size:]
        rows = (self.buffer_next + np.arange(len(obs))) % size
        self.buffer_obs[rows], self.buffer_labels[rows] = obs, labels
        self.buffer_next = int((self.buffer_next + len(obs)) % size)
        self.buffer_size = min(size, self.buffer_size + len(obs))

    # ----- regression --------------------------------------------------------------------------------
    def _regress(self) -> dict[str, float]:
        cfg = self.config
        losses = []
        if self.buffer_size < min(cfg.min_buffer_samples, cfg.buffer_samples):
            return {"distill/loss": float("nan")}
        for _ in range(cfg.updates_per_iter):
            rows = self.rng.integers(self.buffer_size, size=min(cfg.minibatch_size, self.buffer_size))
            obs = torch.from_numpy(self.buffer_obs[rows])
            labels = torch.from_numpy(self.buffer_labels[rows])
            loss = distill_loss(self.student, obs, labels)
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.params, cfg.max_grad_norm)
            self.optimizer.step()
            losses.append(loss.item())
        return {"distill/loss": float(np.mean(losses))}

    def iteration(self) -> dict[str, float]:
        start = time.monotonic()
        stats = self._collect()
        stats.update(self._regress())
        self.iteration_count += 1
        elapsed = time.monotonic() - start
        self.wall_s += elapsed
        stats["perf/samples_per_s"] = self.config.steps_per_iter * self.env.n / elapsed
        return stats

    # ----- probes ------------------------------------------------------------------------------------
    def probe(self) -> dict[str, float]:
        """The trainer's probe set (for the training curve) and the Table-1 grid on ``probe_seed``."""
        from pushstep.experiments.pretrain_eval import TABLE1_ANGLES, TABLE1_FORCES

        tc = self.train_config
        a, f, d = grid(tc.probe_angles_deg, tc.probe_forces_N, (tc.probe_duration_s,))
        res = run_trials(self._student_mean, a, f, d, self.env_config, seconds=4.0, seed=tc.seed)
        out = {"probe/success_rate": float(res.success.mean()), "curriculum/force_max_N": float(self.env.force_max)}
        a, f, d = grid(TABLE1_ANGLES, TABLE1_FORCES, (1.0,))
        table = run_trials(self._student_mean, a, f, d, self.env_config, seed=self.config.probe_seed, noise=True)
        out["table1/success_rate_le_200N"] = float(table.success[f <= 200].mean())
        out["table1/heading_dev_deg"] = float(table.heading_dev_deg.mean())
        out["table1/foot_sliding_cm"] = float(table.foot_sliding_cm.mean())
        return out

    # ----- saving --------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {"student": self.student.state_dict(), "optimizer": self.optimizer.state_dict(),
                "samples": self.samples, "wall_s": self.wall_s, "iteration": self.iteration_count,
                "history": list(self.history), "env": self.env.get_state(), "obs": self.obs.copy(),
                "start_heading": self.start_heading.copy(), "teacher_rolls": self.teacher_rolls.copy(),
                "rng_distill": self.rng.bit_generator.state, "config": dataclasses.asdict(self.config),
                "teacher": self.teacher_path}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.student.load_state_dict(state["student"])
        load_adam_state(self.optimizer, state["optimizer"])
        for group in self.optimizer.param_groups:
            group["lr"] = self.config.lr
        self.samples, self.wall_s, self.iteration_count = state["samples"], state["wall_s"], state["iteration"]
        self.history = list(state["history"])
        self.env.set_state(state["env"])
        self.obs = state["obs"].copy()
        self.start_heading, self.teacher_rolls = state["start_heading"].copy(), state["teacher_rolls"].copy()
        self.rng.bit_generator.state = state["rng_distill"]

    def policy_payload(self) -> dict[str, Any]:
        """A ``policy.pt`` like the trainer's: the student, the teacher's env and training config, and counters
        that add this run's samples and hours to the teacher's."""
        from pushstep.learn.train import humanoid_digest
        from pushstep.learn.train_config import config_to_toml

        teacher = self.teacher_payload
        train_config = replace(self.train_config, actor=self.student.config)
        lineage = list(teacher.get("lineage", [])) + [
            {"path": self.teacher_path, "samples": teacher.get("samples", 0), "wall_s": teacher.get("wall_s", 0.0),
             "role": "distillation teacher"}]
        return {"actor": self.student.state_dict(), "actor_config": dataclasses.asdict(self.student.config),
                "obs_dim": self.student.obs_dim, "act_dim": self.student.act_dim,
                "samples": teacher.get("samples", 0) + self.samples,
                "wall_s": teacher.get("wall_s", 0.0) + self.wall_s,
                "env_config": dataclasses.asdict(self.env_config), "config_toml": config_to_toml(train_config),
                "distill_config_toml": distill_config_toml(self.config), "humanoid_digest": humanoid_digest(),
                "lineage": lineage}

    def close(self) -> None:
        self.env.close()


def distill_loss(student: Actor, obs: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Squared distance between the student's mean action and the label, summed over action dimensions and
    averaged over the batch."""
    return (student.distribution(obs).mean - labels).square().sum(-1).mean()


def distill_config_toml(config: DistillConfig) -> str:
    from pushstep.learn.train_config import config_to_toml

    return config_to_toml(config)


def distill(config: DistillConfig, teacher: str | Path, out_dir: str | Path, resume: bool = False,
            stop_after_iterations: int | None = None, progress: bool = True) -> dict[str, Any]:
    """Run (or continue) a distillation in ``out_dir``; returns the final counters. ``stop_after_iterations``
    ends early as if killed right after a checkpoint (for tests)."""
    from torch.utils.tensorboard import SummaryWriter
    from tqdm import tqdm

    from pushstep.io.atomic import atomic_write, write_json

    out = Path(out_dir)
    ckpt_path = out / CHECKPOINT_NAME
    if ckpt_path.exists() and not resume:
        raise ValueError(f"{ckpt_path} exists: pass --resume to continue it, or choose another --out")
    if not Path(teacher).is_file():
        raise ValueError(f"teacher: {teacher} does not exist")
    out.mkdir(parents=True, exist_ok=True)
    run = Distiller(config, teacher)
    if resume and ckpt_path.exists():
        state = load_checkpoint(ckpt_path)
        saved = DistillConfig(**state["config"])
        if replace(saved, **{k: getattr(config, k) for k in RESUME_MAY_CHANGE}) != config:
            raise ValueError(f"config differs from {ckpt_path}'s beyond {', '.join(RESUME_MAY_CHANGE)}; its "
                             f"config is in {out / 'distill.toml'}")
        run.load_state_dict(state)
        set_rng_states(state["rng"])
        print(f"resuming from {ckpt_path} (iteration {run.iteration_count}, {run.samples} samples; the label "
              "buffer starts empty)", flush=True)
    else:
        name = "pretrain_history.json" if Path(teacher).name == "pretrain.pt" else "history.json"
        teacher_history = Path(teacher).with_name(name)
        if teacher_history.is_file():  # the teacher's training curve carries on
            run.history = json.loads(teacher_history.read_text())
    atomic_write(out / "distill.toml", lambda tmp: Path(tmp).write_text(distill_config_toml(config)))
    writer = SummaryWriter(str(out / "tb"), purge_step=run.samples if run.samples else None)
    teacher_samples, teacher_wall_s = run.teacher_payload.get("samples", 0), run.teacher_payload.get("wall_s", 0.0)

    def checkpoint() -> None:
        save_checkpoint(ckpt_path, run.state_dict())
        save_checkpoint(out / "policy.pt", run.policy_payload())
        write_json(out / "history.json", run.history)

    bar = tqdm(total=config.total_samples, initial=run.samples, unit="sample", unit_scale=True,
               disable=not progress, dynamic_ncols=True, mininterval=5.0)
    clock = CheckpointClock(config.checkpoint_minutes, checkpoint, stop_after_iterations)
    try:
        while run.samples < config.total_samples:
            stats = run.iteration()
            if run.iteration_count % config.probe_every_iters == 0:
                stats.update(run.probe())
                run.history.append({"samples": teacher_samples + run.samples,
                                    "wall_h": (teacher_wall_s + run.wall_s) / 3600.0,
                                    "probe/success_rate": stats["probe/success_rate"],
                                    "curriculum/force_max_N": stats["curriculum/force_max_N"],
                                    "distill/loss": stats["distill/loss"] if math.isfinite(stats["distill/loss"])
                                    else None})
                bar.write(f"iter {run.iteration_count} samples {run.samples} loss {stats['distill/loss']:.4f} probe "
                          f"success {stats['probe/success_rate']:.3f} table1 success<=200N "
                          f"{stats['table1/success_rate_le_200N']:.3f} heading {stats['table1/heading_dev_deg']:.1f} "
                          f"sliding {stats['table1/foot_sliding_cm']:.1f}")
            for key, value in stats.items():
                if isinstance(value, float) and math.isfinite(value):
                    writer.add_scalar(key, value, run.samples)
            bar.update(config.steps_per_iter * run.env.n)
            bar.set_postfix(sps=f"{stats['perf/samples_per_s']:.0f}", loss=f"{stats['distill/loss']:.4f}", refresh=False)
            if clock.tick():
                break
        checkpoint()
    finally:
        bar.close()
        writer.close()
        run.close()
    return {"iterations": run.iteration_count, "samples": run.samples, "wall_s": run.wall_s}
