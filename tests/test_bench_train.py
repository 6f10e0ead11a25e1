from pathlib import Path

import numpy as np
import torch

from pushstep.learn.bench import bench_train
from pushstep.learn.train_config import load_config

torch.set_num_threads(1)
SMOKE = Path(__file__).resolve().parents[1] / "configs" / "pretrain-smoke.toml"


def test_bench_train_keys():
    result = bench_train(load_config(SMOKE), iterations=1, warmup=0)
    assert result["samples_per_s"] > 0 and result["raw_physics_samples_per_s"] > 0
    assert 0 < result["physics_fraction"] < 1 and 0 < result["update_fraction"] < 1
    assert result["cpu_us_per_sample"] > 0 and 0 < result["cores_busy"] < 4.5  # scene threads, collector, learner
    # Ratios of two timings: on a shared machine any positive value can happen (a thread speedup of 0.41 once
    # while nothing else ran), so only their being measured is checked; their size belongs to the benchmark.
    for key in ("ratio_to_raw_physics", "physics_thread_speedup"):
        assert np.isfinite(result[key]) and result[key] > 0, key
    assert result["update_mflop_per_sample"] > 0 and result["matmul_gflops"] > 0
    bound = 1e3 * result["matmul_gflops"] / result["update_mflop_per_sample"]
    assert abs(result["update_bound_samples_per_s"] - bound) < 1e-6 * bound


def test_default_bench_runs_the_shipped_policys_training_config():
    from pushstep.learn.bench import SHIPPED_CONFIG, bench_config

    shipped = load_config(SHIPPED_CONFIG)
    assert bench_config(None) == shipped
    assert bench_config(SMOKE) == load_config(SMOKE)
    # the built-in defaults are a different recipe (e.g. bfloat16 layers, no symmetry loss)
    assert bench_config(None) != load_config(None)


def test_update_flops_are_those_of_the_networks_products():
    """The profiler's count of one update's matrix products lies between the PPO minibatches' forward
    passes plus weight gradients (2x forward) and a bound of what the update computes: forward and both
    backward products of every minibatch (3x), the one-off value and log-probability passes, and the
    discriminator's reward pass and updates (forward, backward and the gradient penalty's double backward)."""
    from pushstep.learn.bench import update_matmul_flops
    from pushstep.learn.train import Trainer

    cfg = load_config(SMOKE)
    trainer = Trainer(cfg)
    try:
        flops = update_matmul_flops(trainer)

        def forward(widths: list[int], samples: int, heads: int = 1) -> int:
            return 2 * samples * heads * sum(a * b for a, b in zip(widths[:-1], widths[1:]))

        batch, obs = cfg.samples_per_iter, trainer.obs_dim
        ppo_pass = (forward([obs, *cfg.actor.hidden, trainer.act_dim], batch)
                    + forward([obs, *cfg.critic.hidden, 3], batch))
        window = int(np.prod(trainer.real.shape[1:]))
        disc_pass = forward([window, *cfg.disc.hidden, 1], 1, cfg.disc.ensemble)
        disc = disc_pass * (batch + 5 * cfg.disc_updates_per_iter * 2 * cfg.disc_minibatch)
        assert 2 * cfg.ppo.epochs * ppo_pass < flops < (3 * cfg.ppo.epochs + 2) * ppo_pass + disc
    finally:
        trainer.close()
