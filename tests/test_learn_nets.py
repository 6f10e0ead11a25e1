import math

import pytest
import torch

from pushstep.learn.nets import Actor, ActorConfig, CriticConfig, MultiCritic

torch.set_num_threads(1)


def test_actor_initial_distribution_and_act():
    torch.manual_seed(0)
    actor = Actor(6, 3, ActorConfig(hidden=(32, 16), activation="relu6"))
    obs = torch.randn(8, 6)
    dist = actor.distribution(obs)
    assert dist.mean.shape == (8, 3)
    torch.testing.assert_close(dist.stddev, torch.full((8, 3), 0.05))
    assert dist.mean.abs().max().item() < 0.1  # small last-layer init
    action, logp = actor.act(obs)
    assert action.shape == (8, 3) and logp.shape == (8,)
    torch.testing.assert_close(logp, dist.log_prob(action).sum(-1))
    mean_action, _ = actor.act(obs, deterministic=True)
    torch.testing.assert_close(mean_action, dist.mean)
    assert len(actor.hidden) == 2 and isinstance(actor.activation, torch.nn.ReLU6)
    torch.testing.assert_close(actor.features(actor.obs_norm(obs)).shape, torch.Size([8, 16]))


def test_log_std_is_clamped_and_state_dependent_option():
    actor = Actor(4, 2, ActorConfig(hidden=(16,), init_std=0.05))
    assert actor.log_std_param is not None
    with torch.no_grad():
        actor.log_std_param.fill_(5.0)
    assert torch.allclose(actor.distribution(torch.zeros(1, 4)).stddev, torch.ones(1, 2))
    with torch.no_grad():
        actor.log_std_param.fill_(-20.0)
    assert torch.allclose(actor.distribution(torch.zeros(1, 4)).stddev, torch.full((1, 2), 0.01))
    # a floor above the learned std (a resumed run raising the exploration) lifts it, the mean stays
    floored = Actor(4, 2, ActorConfig(hidden=(16,), init_std=0.05, min_std=0.1))
    floored.load_state_dict(actor.state_dict())
    assert torch.allclose(floored.distribution(torch.zeros(1, 4)).stddev, torch.full((1, 2), 0.1))
    assert torch.equal(floored.distribution(torch.ones(1, 4)).mean, actor.distribution(torch.ones(1, 4)).mean)
    with pytest.raises(ValueError, match="min_std"):
        Actor(4, 2, ActorConfig(min_std=0.5, max_std=0.3))

    dependent = Actor(4, 2, ActorConfig(hidden=(16,), state_dependent_std=True, init_std=0.2))
    assert dependent.log_std_param is None and dependent.log_std_head is not None
    std = dependent.distribution(torch.randn(10, 4)).stddev
    assert torch.allclose(std, torch.full_like(std, 0.2), rtol=0.1)
    assert std.std().item() > 0.0


def test_multicritic_shape_and_popart_preserves_outputs():
    torch.manual_seed(1)
    critic = MultiCritic(5, 3, CriticConfig(hidden=(16, 16)))
    obs = torch.randn(7, 5)
    assert critic(obs).shape == (7, 3)
    before = critic.value(obs)
    critic.update_return_stats(torch.randn(200, 3) * torch.tensor([1.0, 10.0, 0.1]) + torch.tensor([5.0, -3.0, 0.0]))
    assert not torch.allclose(critic.return_norm.mean, torch.zeros(3, dtype=torch.float64))
    torch.testing.assert_close(critic.value(obs), before, rtol=1e-4, atol=1e-5)
    assert math.isinf(critic.return_norm.clip)


def test_widened_networks_compute_what_the_old_ones_did():
    from pushstep.learn.widen import FIRST_LAYER, widen_adam_state, widen_network_state

    torch.manual_seed(0)
    old = Actor(6, 3, ActorConfig(hidden=(8, 8)))
    old.obs_norm.update(torch.randn(50, 6) * 3 + 1)
    opt = torch.optim.Adam(old.parameters(), lr=1e-3)
    old.distribution(torch.randn(4, 6)).mean.sum().backward()
    opt.step()
    new = Actor(8, 3, ActorConfig(hidden=(8, 8)))
    new.load_state_dict(widen_network_state(old.state_dict(), 8))
    obs = torch.randn(5, 6)
    extra = torch.randn(5, 2) * 10
    torch.testing.assert_close(new.distribution(torch.cat([obs, extra], 1)).mean, old.distribution(obs).mean)
    widened = widen_adam_state(opt.state_dict(), tuple(old.state_dict()[FIRST_LAYER].shape), 8)
    new_opt = torch.optim.Adam(new.parameters(), lr=1e-3)
    new_opt.load_state_dict(widened)
    moments = [m["exp_avg"] for m in new_opt.state_dict()["state"].values()]
    assert any(tuple(m.shape) == (8, 8) and torch.all(m[:, 6:] == 0) for m in moments)


def test_a_split_value_head_predicts_the_whole_for_each_part_and_keeps_the_other_heads():
    from pushstep.learn.widen import split_value_head

    torch.manual_seed(0)
    old = MultiCritic(6, 3, CriticConfig(hidden=(8, 8)))
    old.update_return_stats(torch.randn(40, 3) * torch.tensor([1.0, 5.0, 2.0]) + 3)
    opt = torch.optim.Adam(old.parameters(), lr=1e-3)
    old(torch.randn(4, 6)).square().sum().backward()
    opt.step()
    state, opt_state = split_value_head(old.state_dict(), opt.state_dict(), head=1, copies=3)
    new = MultiCritic(6, 5, CriticConfig(hidden=(8, 8)))
    new.load_state_dict(state)
    new_opt = torch.optim.Adam(new.parameters(), lr=1e-3)
    new_opt.load_state_dict(opt_state)
    obs = torch.randn(7, 6)
    before, after = old.value(obs), new.value(obs)
    torch.testing.assert_close(after[:, [0, 4]], before[:, [0, 2]])
    for k in (1, 2, 3):
        torch.testing.assert_close(after[:, k], before[:, 1])
    moments = {tuple(m["exp_avg"].shape) for m in new_opt.state_dict()["state"].values()}
    assert (5, 8) in moments and (5,) in moments
    with pytest.raises(ValueError, match="out of range"):
        split_value_head(old.state_dict(), opt.state_dict(), head=3, copies=2)


@pytest.mark.parametrize("layer", [0, 1])
def test_bf16_layers_round_only_to_bfloat16_precision_and_train_float32_weights(layer):
    torch.manual_seed(0)
    obs = torch.randn(512, 40)
    exact = Actor(40, 6, ActorConfig(hidden=(64, 32)))
    fast = Actor(40, 6, ActorConfig(hidden=(64, 32), bf16_input_layer=layer == 0, bf16_hidden_layers=layer == 1))
    fast.load_state_dict(exact.state_dict())
    h = exact.activation(exact.hidden[0](obs))
    pre_exact = exact.hidden[layer](obs if layer == 0 else h)
    pre_fast = fast.input_layer(obs) if layer == 0 else fast.hidden_layer(1, h)
    assert pre_fast.dtype == torch.float32
    error = (pre_fast - pre_exact).abs().max() / pre_exact.abs().max()
    assert 0 < error < 2 ** -7  # rounded, but only to bfloat16's 8-bit mantissa
    other = fast.hidden_layer(1, h) if layer == 0 else fast.input_layer(obs)
    torch.testing.assert_close(other, exact.hidden[1 - layer](h if layer == 0 else obs), rtol=0, atol=0)
    fast.distribution(obs).mean.square().sum().backward()
    grad = fast.hidden[layer].weight.grad
    assert grad is not None and grad.dtype == torch.float32 and grad.abs().sum() > 0
    # A batch cast to bfloat16 beforehand (once for many minibatches) gives the same float32 result.
    if layer == 0:
        assert fast.input_dtype == torch.bfloat16 and exact.input_dtype == torch.float32
        torch.testing.assert_close(fast.input_layer(obs.to(torch.bfloat16)), pre_fast, rtol=0, atol=0)
