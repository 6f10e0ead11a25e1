"""``pushstep bench train``: end-to-end training throughput against raw physics on the same scenes."""
from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from pushstep.learn.train import TrainConfig, Trainer, load_config


def raw_physics_samples_per_s(trainer: Trainer, steps: int, threads: bool = True) -> float:
    """Agent control steps per second of the env's scenes stepped alone (no policy, observations or
    rewards), on the env's scene threads or (``threads`` False) one scene after the other on this one."""
    env = trainer.env
    step = (lambda part: part.sim.control_step())
    start = time.perf_counter()
    for _ in range(steps):
        if env.pool is None or not threads:
            for part in env.parts:
                step(part)
        else:
            list(env.pool.map(step, env.parts))
    return env.n * steps / (time.perf_counter() - start)


def bench_train(config: TrainConfig | str | Path | None = None, iterations: int = 20, warmup: int = 1) -> dict[str, Any]:
    """Run ``warmup`` + ``iterations`` training iterations of ``config`` (default: configs/pretrain.toml's
    defaults) and time them. Raw physics is timed just before and just after (the machine is shared and its
    speed drifts: six iterations and one short raw burst gave ratios from 0.24 to 0.44 in one hour).

    ``cpu_us_per_sample`` (process CPU time over the timed iterations) and ``cores_busy`` tell work from
    waiting; ``physics_thread_speedup`` is raw physics on the scene threads over the same scenes stepped one
    after the other: how much a second thread adds on this machine (2 only if its cores are independent)."""
    cfg = config if isinstance(config, TrainConfig) else load_config(config)
    if iterations < 1:
        raise ValueError("bench: iterations must be at least 1")
    trainer = Trainer(replace(cfg, probe_every_iters=10**9))
    raw_steps = max(4 * cfg.steps_per_iter, 30)
    try:
        raw_before = raw_physics_samples_per_s(trainer, raw_steps)
        sequential = raw_physics_samples_per_s(trainer, raw_steps, threads=False)
        trainer.obs = trainer.env.reset()  # training starts from fresh episodes, as without this measurement
        for _ in range(warmup):
            trainer.iteration()
        cpu_start = time.process_time()
        stats = [trainer.iteration() for _ in range(iterations)]
        cpu = time.process_time() - cpu_start
        samples = iterations * cfg.samples_per_iter
        wall = sum(cfg.samples_per_iter / s["perf/samples_per_s"] for s in stats)  # time between updates
        physics = float(np.mean([s["perf/physics_fraction"] for s in stats]))
        update = float(np.mean([s["perf/update_fraction"] for s in stats]))
        trainer.drain()
        trainer.env.reset()
        raw = 0.5 * (raw_before + raw_physics_samples_per_s(trainer, raw_steps))
    finally:
        trainer.close()
    end_to_end = samples / wall
    return {"samples_per_s": end_to_end, "physics_fraction": physics, "update_fraction": update,
            "raw_physics_samples_per_s": raw, "ratio_to_raw_physics": end_to_end / raw,
            "cpu_us_per_sample": 1e6 * cpu / samples, "cores_busy": cpu * end_to_end / samples,
            "physics_thread_speedup": raw_before / sequential,
            "n_envs": cfg.env.n_envs, "n_scenes": cfg.env.n_scenes, "torch_threads": cfg.torch_threads,
            "samples_per_iter": cfg.samples_per_iter, "iterations": iterations}
