from pathlib import Path

import torch

from pushstep.learn.bench import bench_train
from pushstep.learn.train import load_config

torch.set_num_threads(1)
SMOKE = Path(__file__).resolve().parents[1] / "configs" / "pretrain-smoke.toml"


def test_bench_train_keys():
    result = bench_train(load_config(SMOKE), iterations=1, warmup=0)
    assert result["samples_per_s"] > 0 and result["raw_physics_samples_per_s"] > 0
    assert 0 < result["physics_fraction"] < 1 and 0 < result["update_fraction"] < 1
    assert 0 < result["ratio_to_raw_physics"] < 1.5
    assert result["cpu_us_per_sample"] > 0 and 0 < result["cores_busy"] < 4.5  # scene threads, collector, learner
    assert 0.5 < result["physics_thread_speedup"] < 2.5
