import numpy as np
import pytest
import torch

from pushstep.learn.nets import Actor, ActorConfig, CriticConfig, MultiCritic
from pushstep.learn.ppo import PPOBatch, PPOConfig, PPOUpdater
from pushstep.learn.smoothness import interior_steps, quiet_steps, second_difference_loss

torch.set_num_threads(1)


def test_interior_steps_skip_episode_ends_and_the_batch_edges():
    ends = np.zeros((4, 2), dtype=bool)
    ends[1, 0] = True  # env 0's episode ends at step 1: steps 1 and 2 lack a same-episode neighbour
    assert interior_steps(ends).tolist() == [1 * 2 + 1, 2 * 2 + 1]
    assert interior_steps(np.zeros((2, 3), dtype=bool)).size == 0
    with pytest.raises(ValueError, match="ends"):
        interior_steps(np.zeros(4, dtype=bool))


def test_quiet_steps_keep_the_interior_samples_of_agents_standing_still():
    interior = np.array([2, 3, 4, 5])  # flat t * 2 + i over T = 4 steps, N = 2 envs
    speed = np.array([[0.0, 0.0], [0.05, 0.3], [0.02, 0.01], [0.0, 0.0]])
    both_feet = np.array([[True, True], [True, True], [True, False], [True, True]])
    # (1, 0) still; (1, 1) walking; (2, 0) still; (2, 1) on one foot
    assert quiet_steps(interior, speed, both_feet, 0.1).tolist() == [2, 4]
    assert quiet_steps(interior, speed, both_feet, 1.0).tolist() == [2, 3, 4]
    with pytest.raises(ValueError, match="max_speed"):
        quiet_steps(interior, speed, both_feet, 0.0)


def test_second_difference_is_zero_on_a_ramp_and_largest_on_alternation():
    t = torch.arange(3.0)[:, None].repeat(1, 5)  # 5 action dims that move linearly in time
    assert second_difference_loss(t[0:1], t[1:2], t[2:3]).item() == 0.0
    one = torch.ones(1, 2)
    assert second_difference_loss(one, -one, one, eps=0.0).item() == pytest.approx(np.sqrt(2 * 16.0))
    # Gain 2 - 2 cos(omega): a period-4 oscillation is taxed 45 times more than a 1 Hz one at 30 Hz.
    def loss_of(period: float) -> float:
        s = torch.sin(2 * torch.pi * torch.arange(3.0) / period + 0.3)[:, None]
        return second_difference_loss(s[0:1], s[1:2], s[2:3], eps=0.0).item() / abs(s[1, 0].item())
    assert loss_of(4.0) / loss_of(30.0) == pytest.approx(2.0 / (2 - 2 * np.cos(2 * np.pi / 30)), rel=1e-3)
    # Every sample pulls alike: the gradient's size does not grow with the amplitude (beyond eps).
    for amplitude in (0.05, 5.0):
        centre = (-amplitude * one).requires_grad_()
        second_difference_loss(amplitude * one, centre, amplitude * one).backward()
        assert centre.grad.norm().item() == pytest.approx(2.0, rel=1e-3)


def test_smoothness_weight_damps_an_actor_that_follows_a_fast_oscillation():
    torch.manual_seed(0)
    steps, n, dim, act = 32, 16, 6, 4
    t = torch.arange(steps, dtype=torch.float32)[:, None, None]
    obs = torch.randn(steps, n, dim) * 0.1
    obs[..., 0] = torch.sin(torch.pi * t[..., 0] / 2)      # a period-4 signal the actor should not follow
    obs[..., 1] = (t[..., 0] / steps).expand(steps, n)    # a slow ramp
    flat = obs.reshape(steps * n, dim)
    actor = Actor(dim, act, ActorConfig(hidden=(32,)))
    with torch.no_grad():
        actor.mean_head.weight.normal_(0, 0.5)
    critic = MultiCritic(dim, 1, CriticConfig(hidden=(16,)))
    interior = torch.from_numpy(interior_steps(np.zeros((steps, n), dtype=bool)))

    def loss() -> float:
        with torch.no_grad():
            mean = actor.distribution(flat).mean
        return second_difference_loss(mean[interior - n], mean[interior], mean[interior + n]).item()

    before = loss()
    config = PPOConfig(epochs=2, minibatch_size=128, actor_lr=1e-3, target_kl=None, smoothness_weight=1.0)
    updater = PPOUpdater(actor, critic, [1.0], config)
    actions, logp = actor.act(flat)
    zero = torch.zeros(steps * n, 1)  # no reward signal: only the smoothness term moves the actor
    for _ in range(20):
        stats = updater.update(PPOBatch(flat, actions, logp, zero, zero, interior=interior, env_stride=n))
    assert loss() < 0.1 * before
    assert stats["smoothness_loss"] > 0
    with pytest.raises(ValueError, match="smoothness_weight"):
        PPOUpdater(actor, critic, [1.0], PPOConfig(smoothness_weight=-1.0))
    with pytest.raises(ValueError, match="smoothness_still_speed"):
        PPOUpdater(actor, critic, [1.0], PPOConfig(smoothness_still_speed=float("nan")))
