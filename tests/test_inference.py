import pytest
import torch

from pushstep.learn.adaptnet import AdaptedActor
from pushstep.learn.inference import FrozenActor
from pushstep.learn.nets import Actor, ActorConfig


def _trained_like_actor(bf16: bool, state_dependent_std: bool, seed: int = 0) -> Actor:
    """An actor whose normaliser and parameters are far from their initial values (as after training)."""
    torch.manual_seed(seed)
    actor = Actor(40, 6, ActorConfig(hidden=(32, 16), bf16_input_layer=bf16, bf16_hidden_layers=bf16,
                                     state_dependent_std=state_dependent_std, min_std=0.01, max_std=1.0))
    actor.obs_norm.update(torch.randn(2000, 40) * 3.0 + 1.5)
    with torch.no_grad():
        for p in actor.parameters():
            p.add_(0.3 * torch.randn_like(p))
    return actor


@pytest.mark.parametrize("bf16", [False, True])
@pytest.mark.parametrize("state_dependent_std", [False, True])
def test_frozen_actor_gives_the_actors_distribution_bit_for_bit(bf16, state_dependent_std):
    actor = _trained_like_actor(bf16, state_dependent_std)
    obs = torch.randn(64, 40) * 8.0  # beyond the normaliser's clip for some entries
    with torch.no_grad():
        dist = actor.distribution(obs)
    mean, std = FrozenActor(actor).mean_and_std(obs)
    assert torch.equal(mean, dist.mean)
    assert torch.equal(std, dist.stddev)


def test_frozen_actor_is_a_snapshot():
    actor = _trained_like_actor(False, False)
    frozen = FrozenActor(actor)
    obs = torch.randn(8, 40)
    before, _ = frozen.mean_and_std(obs)
    with torch.no_grad():
        actor.mean_head.bias.add_(1.0)
        actor.obs_norm.update(torch.randn(100, 40) + 10.0)
    after, _ = frozen.mean_and_std(obs)
    assert torch.equal(before, after)
    assert not torch.allclose(FrozenActor(actor).mean_and_std(obs)[0], before)


def test_frozen_actor_refuses_wrapped_actors():
    actor = _trained_like_actor(False, False)
    with pytest.raises(ValueError, match="plain Actor"):
        FrozenActor(AdaptedActor(actor, extra_dim=4))
