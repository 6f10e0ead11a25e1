"""The scaled exploration noise and the density PPO takes of it."""
import numpy as np
import pytest
import torch

from pushstep.learn.exploration_noise import antisymmetric_dimension, behaviour_log_prob, shape_noise, symmetric_part
from pushstep.learn.mirror import SignedPermutation, action_mirror

TOY = SignedPermutation(np.array([1, 0, 2, 3]), np.array([1.0, 1.0, -1.0, 1.0]))
"""Joints 0 and 1 swap sides, joint 2 changes sign, joint 3 is its own mirror image."""


def test_antisymmetric_dimension_counts_the_mirrors_negated_directions():
    assert antisymmetric_dimension(TOY) == 2  # (x0 - x1) and x2
    mirror = action_mirror()
    pairs = int(np.sum(mirror.index != np.arange(len(mirror.index)))) // 2
    flipped = int(np.sum((mirror.index == np.arange(len(mirror.index))) & (mirror.sign < 0)))
    assert antisymmetric_dimension(mirror) == pairs + flipped > 0


def test_shaped_noise_keeps_the_symmetric_part_and_scales_the_rest():
    xi = torch.randn(20000, 4, generator=torch.Generator().manual_seed(0))
    scale = torch.full((20000,), 0.1)
    noise = shape_noise(xi, scale, TOY)
    sym = symmetric_part(noise, TOY)
    torch.testing.assert_close(sym, symmetric_part(xi, TOY))
    anti = noise - sym
    torch.testing.assert_close(anti, 0.1 * (xi - symmetric_part(xi, TOY)))
    # the mirror image of the noise differs from it by twice its antisymmetric part only
    torch.testing.assert_close(noise - TOY(noise), 2 * anti)
    torch.testing.assert_close(shape_noise(xi, scale, None), 0.1 * xi)


@pytest.mark.parametrize("mirror", [None, TOY], ids=["all-noise", "antisymmetric-part"])
def test_behaviour_log_prob_is_the_density_of_the_shaped_gaussian(mirror):
    torch.manual_seed(1)
    mean, std = torch.randn(6, 4), 0.05 + torch.rand(6, 4)
    scale = torch.tensor([1.0, 0.5, 0.25, 0.1, 0.05, 1.0])
    actions = mean + std * shape_noise(torch.randn(6, 4), scale, mirror)
    got = behaviour_log_prob(torch.distributions.Normal(mean, std), actions, scale, mirror)
    eye = torch.eye(4)
    if mirror is None:
        shaping = [k * eye for k in scale]
    else:
        reflect = TOY(eye)  # rows: M applied to each basis vector -> M^T = M for a signed permutation
        projector = 0.5 * (eye + reflect)
        shaping = [projector + k * (eye - projector) for k in scale]
    for b in range(6):
        factor = torch.diag(std[b]) @ shaping[b]  # action noise = factor @ xi
        expected = torch.distributions.MultivariateNormal(mean[b], factor @ factor.T).log_prob(actions[b])
        torch.testing.assert_close(got[b], expected, rtol=1e-4, atol=1e-4)
