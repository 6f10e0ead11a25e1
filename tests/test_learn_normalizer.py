import math

import numpy as np
import torch

from pushstep.learn.normalizer import RunningNorm

torch.set_num_threads(1)


def test_running_statistics_match_numpy_over_batches():
    rng = np.random.default_rng(0)
    batches = [rng.normal(loc=3.0, scale=s, size=(n, 4)) for n, s in [(7, 0.5), (1, 2.0), (50, 1.0), (13, 4.0)]]
    norm = RunningNorm(4)
    for batch in batches:
        norm.update(torch.as_tensor(batch, dtype=torch.float32))
    everything = np.concatenate([b.astype(np.float32).astype(np.float64) for b in batches])
    # each float32 batch's moments are taken in float32 (relative error ~1e-7), then merged in float64
    np.testing.assert_allclose(norm.mean.numpy(), everything.mean(axis=0), rtol=1e-6)
    np.testing.assert_allclose(norm.var.numpy(), everything.var(axis=0), rtol=1e-6)
    assert norm.count.item() == len(everything)
    exact = RunningNorm(4)
    for batch in batches:
        exact.update(torch.as_tensor(batch.astype(np.float32).astype(np.float64)))
    np.testing.assert_allclose(exact.mean.numpy(), everything.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(exact.var.numpy(), everything.var(axis=0), rtol=1e-12)


def test_forward_normalises_and_clamps():
    norm = RunningNorm(2, clip=5.0)
    norm.update(torch.tensor([[0.0, 10.0], [2.0, 30.0]]))  # mean (1, 20), std (1, 10)
    out = norm(torch.tensor([[1.0, 40.0], [100.0, -1000.0]]))
    torch.testing.assert_close(out, torch.tensor([[0.0, 2.0], [5.0, -5.0]]))
    assert out.dtype == torch.float32
    torch.testing.assert_close(norm.denormalize(torch.tensor([[1.0, 1.0]])), torch.tensor([[2.0, 30.0]]))


def test_unclipped_norm_and_state_dict_roundtrip():
    norm = RunningNorm(3, clip=math.inf)
    norm.update(torch.randn(100, 3) * 0.1)
    assert norm(torch.full((1, 3), 1e3)).min().item() > 5.0
    restored = RunningNorm(3, clip=math.inf)
    restored.load_state_dict(norm.state_dict())
    x = torch.randn(5, 3)
    torch.testing.assert_close(restored(x), norm(x))
    assert set(norm.state_dict()) == {"mean", "var", "count"}


def test_same_as_tells_normalisers_that_map_alike():
    batch = torch.randn(64, 3) * 2.0 + 1.0
    first, second = RunningNorm(3), RunningNorm(3)
    first.update(batch)
    second.update(batch)
    assert first.same_as(second)
    assert torch.equal(first(batch), second(batch))
    second.update(batch[:5])
    assert not first.same_as(second)
    assert not first.same_as(RunningNorm(3, clip=2.0)) and not RunningNorm(3).same_as(RunningNorm(3, clip=2.0))
