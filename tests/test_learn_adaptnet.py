import torch

from pushstep.learn.adaptnet import AdaptedActor
from pushstep.learn.nets import Actor, ActorConfig

torch.set_num_threads(1)


def _pretrained(state_dependent_std: bool, bf16: bool = False) -> Actor:
    torch.manual_seed(0)
    actor = Actor(6, 3, ActorConfig(hidden=(32, 16, 8), state_dependent_std=state_dependent_std,
                                    bf16_input_layer=bf16, bf16_hidden_layers=bf16))
    actor.obs_norm.update(torch.randn(100, 6) * 2.0 + 1.0)
    with torch.no_grad():  # a "trained" actor: mean head no longer tiny
        actor.mean_head.weight.normal_()
    return actor


def test_identity_at_initialisation():
    for state_dependent_std, bf16 in ((False, False), (True, False), (False, True)):
        base = _pretrained(state_dependent_std, bf16)  # bf16: the adapter must run the base in its precision
        adapted = AdaptedActor(base, extra_dim=4)
        adapted.update_normalizers(torch.randn(50, 10) * 3.0)
        obs = torch.randn(20, 10) * 2.0
        expected = base.distribution(obs[:, :6])
        got = adapted.distribution(obs)
        torch.testing.assert_close(got.mean, expected.mean, rtol=0, atol=0)
        torch.testing.assert_close(got.stddev, expected.stddev, rtol=0, atol=0)


def test_frozen_base_and_gradients_reach_only_new_parameters():
    base = _pretrained(False)
    base_state = {k: v.clone() for k, v in base.state_dict().items()}
    adapted = AdaptedActor(base, extra_dim=4)
    assert all(not p.requires_grad for p in base.parameters())
    new_params = [p for p in adapted.parameters() if p.requires_grad]
    assert len(new_params) == 2 + 2 + 2 * 2 + 2  # injection in/out, two internal adapters, mean adapter

    obs = torch.randn(16, 10)
    loss = adapted.distribution(obs).log_prob(torch.ones(16, 3)).sum()
    loss.backward()
    assert all(p.grad is None for p in base.parameters())
    assert adapted.injection_output.weight.grad.abs().sum().item() > 0.0
    assert adapted.mean_adapter.weight.grad.abs().sum().item() > 0.0
    assert adapted.internal_adapters[-1].weight.grad.abs().sum().item() > 0.0

    optimizer = torch.optim.SGD(new_params, lr=0.1)
    optimizer.step()
    for name, value in base.state_dict().items():
        torch.testing.assert_close(value, base_state[name], rtol=0, atol=0)
    changed = adapted.distribution(obs).mean
    assert not torch.allclose(changed, base.distribution(obs[:, :6]).mean)
