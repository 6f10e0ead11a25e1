"""``pushstep bench train``: end-to-end training throughput against raw physics on the same scenes."""
from __future__ import annotations

import contextlib
import os
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pushstep.experiments.pretrain_eval import DEFAULT_POLICY
from pushstep.learn.envs import PushRecoveryEnv
from pushstep.learn.train import Trainer
from pushstep.learn.train_config import TrainConfig, load_config, slow_bf16_note

SHIPPED_CONFIG = DEFAULT_POLICY.with_suffix(".toml")
"""The full training config of the shipped policy (``train ship`` writes it beside the policy): the default
benchmark."""


def raw_physics_samples_per_s(env: PushRecoveryEnv, steps: int, threads: bool = True) -> float:
    """Agent control steps per second of the env's scenes stepped alone (no policy, observations or
    rewards), on the env's scene threads or (``threads`` False) one scene after the other on this one."""
    step = (lambda part: part.sim.control_step())
    start = time.perf_counter()
    for _ in range(steps):
        if env.pool is None or not threads:
            for part in env.parts:
                step(part)
        else:
            list(env.pool.map(step, env.parts))
    return env.n * steps / (time.perf_counter() - start)


def update_matmul_flops(trainer: Trainer) -> float:
    """Floating-point operations of the matrix products in one update (``Trainer._learn``) of one batch,
    counted by torch's profiler: the work the learning rule sets, whatever the machine. (torch's
    ``FlopCounterMode`` cannot follow the gradient penalty's ``autograd.grad``.)"""
    from torch.profiler import ProfilerActivity, profile

    trainer.drain()
    rollout = trainer.pending if trainer.pending is not None else trainer._collect(trainer.actor)
    trainer.pending = None
    with _quiet_stderr(), profile(activities=[ProfilerActivity.CPU], with_flops=True) as prof:
        trainer._learn(rollout)
    return float(sum(e.flops for e in prof.key_averages() if e.key in ("aten::mm", "aten::addmm", "aten::bmm")))


@contextlib.contextmanager
def _quiet_stderr():
    """Silence file descriptor 2 (the profiler's native library logs its start and stop there)."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def matmul_gflops(rows: int, inner: int, cols: int, seconds: float = 0.3, dtype: torch.dtype = torch.float32) -> float:
    """This machine's rate (GFLOP/s) now, on the torch threads set, for a ``rows x inner`` by ``inner x cols``
    product (the shape of a first layer's minibatch product) in ``dtype``."""
    a, b = torch.randn(rows, inner, dtype=dtype), torch.randn(inner, cols, dtype=dtype)
    torch.mm(a, b)
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        torch.mm(a, b)
        count += 1
    return 2.0 * rows * inner * cols * count / (time.perf_counter() - start) / 1e9


def bench_config(config: TrainConfig | str | Path | None) -> TrainConfig:
    """The config a benchmark runs: ``config`` itself, the TOML file it names, or (None) the shipped
    policy's training config (the built-in defaults where none is shipped)."""
    if isinstance(config, TrainConfig):
        return config
    if config is None and SHIPPED_CONFIG.is_file():
        config = SHIPPED_CONFIG
    return load_config(config)


def bench_train(config: TrainConfig | str | Path | None = None, iterations: int = 20, warmup: int = 1) -> dict[str, Any]:
    """Run ``warmup`` + ``iterations`` training iterations of ``config`` (default: the shipped policy's
    training config, :data:`SHIPPED_CONFIG`, or the built-in defaults where there is none) and time them.
    Raw physics is timed just before and just after (the machine is shared and its speed drifts: six iterations
    and one short raw burst gave ratios from 0.24 to 0.44 in one hour).

    ``cpu_us_per_sample`` (process CPU time over the timed iterations) and ``cores_busy`` tell work from
    waiting; ``physics_thread_speedup`` is raw physics on the scene threads over the same scenes stepped one
    after the other: how much a second thread adds on this machine (2 only if its cores are independent).
    ``update_mflop_per_sample`` counts the update's matrix products per sample, ``matmul_gflops`` times one
    first-layer-sized product here in the actor's input-layer precision (bfloat16 or float32), and
    ``update_bound_samples_per_s`` (their ratio) is the most an update on one core could keep up with if its
    products ran at that rate and nothing else took time."""
    cfg = bench_config(config)
    note = slow_bf16_note(cfg)
    if note:
        print(note, flush=True)
    if iterations < 1:
        raise ValueError("bench: iterations must be at least 1")
    trainer = Trainer(replace(cfg, probe_every_iters=10**9))
    env = trainer.collector.env
    raw_steps = max(4 * cfg.steps_per_iter, 30)
    try:
        raw_before = raw_physics_samples_per_s(env, raw_steps)
        sequential = raw_physics_samples_per_s(env, raw_steps, threads=False)
        trainer.collector.restart()  # training starts from fresh episodes, as without this measurement
        for _ in range(warmup):
            trainer.iteration()
        cpu_start = time.process_time()
        stats = [trainer.iteration() for _ in range(iterations)]
        cpu = time.process_time() - cpu_start
        samples = iterations * cfg.samples_per_iter
        wall = sum(cfg.samples_per_iter / s["perf/samples_per_s"] for s in stats)  # time between updates
        physics = float(np.mean([s["perf/physics_fraction"] for s in stats]))
        update = float(np.mean([s["perf/update_fraction"] for s in stats]))
        flops = update_matmul_flops(trainer)
        gflops = matmul_gflops(cfg.ppo.minibatch_size, trainer.obs_dim, cfg.actor.hidden[0],
                               dtype=trainer.actor.input_dtype)
        trainer.drain()
        env.reset()
        raw = 0.5 * (raw_before + raw_physics_samples_per_s(env, raw_steps))
    finally:
        trainer.close()
    end_to_end = samples / wall
    return {"samples_per_s": end_to_end, "physics_fraction": physics, "update_fraction": update,
            "raw_physics_samples_per_s": raw, "ratio_to_raw_physics": end_to_end / raw,
            "cpu_us_per_sample": 1e6 * cpu / samples, "cores_busy": cpu * end_to_end / samples,
            "physics_thread_speedup": raw_before / sequential,
            "update_mflop_per_sample": flops / cfg.samples_per_iter / 1e6, "matmul_gflops": gflops,
            "update_bound_samples_per_s": gflops * 1e9 / (flops / cfg.samples_per_iter),
            "n_envs": cfg.env.n_envs, "n_scenes": cfg.env.n_scenes, "torch_threads": cfg.torch_threads,
            "samples_per_iter": cfg.samples_per_iter, "iterations": iterations}
