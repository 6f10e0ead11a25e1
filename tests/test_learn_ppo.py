import numpy as np
import pytest
import torch

from pushstep.learn.nets import Actor, ActorConfig, CriticConfig, MultiCritic
from pushstep.learn.exploration_noise import behaviour_log_prob
from pushstep.learn.mirror import SignedPermutation
from pushstep.learn.ppo import PPOBatch, PPOConfig, PPOUpdater, combine_advantages, gae

torch.set_num_threads(1)


def test_gae_hand_computed_with_timeout_and_fall():
    # gamma = lam = 0.5, T = 3, N = 2, K = 2.
    # env 0: no episode end.            col 0: r = 1,2,3, V = 1,2,3,4.      col 1: all zero.
    # env 1: time-out at t=1 (final-obs value 10 in col 0, 4 in col 1), fall at t=2 (V[3] = 100 ignored).
    rewards = torch.zeros(3, 2, 2)
    values = torch.zeros(4, 2, 2)
    rewards[:, 0, 0] = torch.tensor([1.0, 2.0, 3.0])
    values[:, 0, 0] = torch.tensor([1.0, 2.0, 3.0, 4.0])
    rewards[:, 1, 0] = 1.0
    values[:, 1, 0] = torch.tensor([2.0, 2.0, 2.0, 100.0])
    values[3, 1, 1] = 100.0
    dones = torch.tensor([[False, False], [False, False], [False, True]])
    timeouts = torch.tensor([[False, False], [False, True], [False, False]])
    at_timeout = torch.zeros(3, 2, 2)
    at_timeout[1, 1] = torch.tensor([10.0, 4.0])

    adv, ret = gae(rewards, values, dones, timeouts, 0.5, 0.5, at_timeout)

    # env 0 col 0: deltas 1, 1.5, 2 -> A2 = 2, A1 = 1.5 + .25*2 = 2, A0 = 1 + .25*2 = 1.5
    # env 1 col 0: A2 = 1 - 2 = -1 (fall); A1 = 1 + .5*10 - 2 = 4 (cut); A0 = (1 + .5*2 - 2) + .25*4 = 1
    # env 1 col 1: A2 = 0; A1 = .5*4 = 2; A0 = 0 + .25*2 = 0.5
    expected_adv = torch.zeros(3, 2, 2)
    expected_adv[:, 0, 0] = torch.tensor([1.5, 2.0, 2.0])
    expected_adv[:, 1, 0] = torch.tensor([1.0, 4.0, -1.0])
    expected_adv[:, 1, 1] = torch.tensor([0.5, 2.0, 0.0])
    torch.testing.assert_close(adv, expected_adv)
    expected_ret = expected_adv.clone()
    expected_ret[:, 0, 0] += torch.tensor([1.0, 2.0, 3.0])
    expected_ret[:, 1, 0] += 2.0
    torch.testing.assert_close(ret, expected_ret)


def test_gae_timeout_without_final_values_uses_next_value():
    rewards = torch.tensor([[[1.0]], [[1.0]]])
    values = torch.tensor([[[0.0]], [[3.0]], [[7.0]]])
    adv, _ = gae(rewards, values, torch.zeros(2, 1, dtype=torch.bool), torch.tensor([[True], [False]]), 0.5, 1.0)
    # t=1: 1 + .5*7 - 3 = 1.5; t=0: 1 + .5*3 - 0 = 2.5, not chained across the time-out
    torch.testing.assert_close(adv[:, 0, 0], torch.tensor([2.5, 1.5]))


def test_combine_advantages_standardises_columns():
    adv = torch.tensor([[1.0, 100.0], [2.0, 300.0], [3.0, 500.0], [6.0, 100.0]])
    combined = combine_advantages(adv, torch.tensor([0.25, 0.75]))
    col0 = (adv[:, 0] - 3.0) / adv[:, 0].std(correction=0)
    col1 = (adv[:, 1] - 250.0) / adv[:, 1].std(correction=0)
    torch.testing.assert_close(combined, 0.25 * col0 + 0.75 * col1)
    only_first = combine_advantages(adv, torch.tensor([1.0, 0.0]))
    assert abs(only_first.mean().item()) < 1e-6 and abs(only_first.std(correction=0).item() - 1.0) < 1e-5


def test_ppo_improves_gaussian_bandit():
    torch.manual_seed(0)
    actor = Actor(1, 1, ActorConfig(hidden=(16, 16), init_std=0.3))
    critic = MultiCritic(1, 2, CriticConfig(hidden=(16,)))
    config = PPOConfig(epochs=4, minibatch_size=64, actor_lr=3e-3, critic_lr=3e-3, actor_lr_max=1e-2)
    updater = PPOUpdater(actor, critic, reward_weights=[0.5, 0.5], config=config)
    obs = torch.zeros(256, 1)

    def rewards_of(actions: torch.Tensor) -> torch.Tensor:
        error = actions[:, 0] - 0.5
        return torch.stack([-error.square(), -error.abs()], dim=-1)

    initial_reward = rewards_of(actor.act(obs, deterministic=True)[0]).mean().item()
    for _ in range(30):
        actions, logp = actor.act(obs)
        rewards = rewards_of(actions)[None]  # one-step episodes: T = 1, all falls (no bootstrap)
        with torch.no_grad():
            values = torch.cat([critic.value(obs)[None], torch.zeros(1, 256, 2)])
        done = torch.ones(1, 256, dtype=torch.bool)
        adv, ret = gae(rewards, values, done, torch.zeros_like(done), 0.95, 0.95)
        stats = updater.update(PPOBatch(obs, actions, logp, adv[0], ret[0], values[0]))
    final_reward = rewards_of(actor.act(obs, deterministic=True)[0]).mean().item()
    assert final_reward > initial_reward + 0.2  # initial about -0.37, optimum 0
    assert set(stats) >= {"policy_loss", "value_loss_0", "value_loss_1", "approx_kl", "clip_fraction", "actor_lr"}


def test_symmetry_weight_makes_the_actor_mirror_symmetric():
    from pushstep.body.skeleton import skeleton
    from pushstep.learn.envs import OBS_FRAMES
    from pushstep.learn.mirror import observation_mirror, symmetry_loss

    torch.manual_seed(0)
    dim, act = OBS_FRAMES * 16 * 15 + 2, skeleton().dof
    mirror = observation_mirror(OBS_FRAMES, True)
    actor = Actor(dim, act, ActorConfig(hidden=(32,)))
    with torch.no_grad():
        actor.mean_head.weight.normal_(0, 0.3)  # an asymmetric start
    critic = MultiCritic(dim, 2, CriticConfig(hidden=(16,)))
    obs = torch.randn(512, dim)
    before = symmetry_loss(actor, obs, mirror).item()
    config = PPOConfig(epochs=2, minibatch_size=256, actor_lr=1e-3, target_kl=None, symmetry_weight=1.0)
    updater = PPOUpdater(actor, critic, [0.5, 0.5], config, obs_mirror=mirror)
    actions, logp = actor.act(obs)
    zero = torch.zeros(512, 2)  # no reward signal: only the symmetry term moves the actor
    for _ in range(20):
        stats = updater.update(PPOBatch(obs, actions, logp, zero, zero))
    assert symmetry_loss(actor, obs, mirror).item() < 0.2 * before
    assert "symmetry_loss" in stats
    try:
        PPOUpdater(actor, critic, [0.5, 0.5], config)
    except ValueError as error:
        assert "mirror" in str(error)
    else:
        raise AssertionError("symmetry_weight without a mirror must be refused")


def test_update_on_pre_normalised_bf16_inputs_equals_the_plain_update():
    # The trainer normalises a batch once and hands it over; the update must then be the very same
    # computation as when it normalises (and casts to bfloat16) by itself.
    import copy

    torch.manual_seed(3)
    dim = 40
    bf16 = dict(bf16_input_layer=True, bf16_hidden_layers=True)
    actor = Actor(dim, 3, ActorConfig(hidden=(32, 32), **bf16))
    critic = MultiCritic(dim, 2, CriticConfig(hidden=(32,), **bf16))
    obs = 3.0 + 2.0 * torch.randn(512, dim)
    for net in (actor, critic):
        net.obs_norm.update(obs)
    actions, logp = actor.act(obs)
    adv, ret = torch.randn(512, 2), torch.randn(512, 2)
    config = PPOConfig(epochs=2, minibatch_size=128)
    results = []
    for pre in (False, True):
        a, c = copy.deepcopy(actor), copy.deepcopy(critic)
        updater = PPOUpdater(a, c, [0.5, 0.5], config)
        batch = PPOBatch(obs, actions, logp, adv, ret)
        if pre:
            assert c.obs_norm.same_as(a.obs_norm)
            with torch.no_grad():
                normalised = a.normalise(obs)
            batch = PPOBatch(obs, actions, logp, adv, ret, actor_input=normalised, critic_input=normalised)
        torch.manual_seed(7)  # same minibatch order
        stats = updater.update(batch)
        results.append((stats, a.state_dict(), c.state_dict()))
    (s0, a0, c0), (s1, a1, c1) = results
    assert s0 == s1
    for first, second in ((a0, a1), (c0, c1)):
        for key in first:
            assert torch.equal(first[key], second[key]), key


def test_first_step_cloning_pulls_the_mean_toward_its_better_than_expected_actions_only():
    def run(weight: float, sign: float) -> tuple[float, dict]:
        torch.manual_seed(0)
        actor = Actor(2, 1, ActorConfig(hidden=(16,), init_std=0.3))
        critic = MultiCritic(2, 1, CriticConfig(hidden=(16,)))
        config = PPOConfig(epochs=2, minibatch_size=64, actor_lr=1e-3, target_kl=None, first_step_bc_weight=weight)
        updater = PPOUpdater(actor, critic, reward_weights=[1.0], config=config)
        leg = torch.where(torch.arange(128) % 2 == 0, 1.0, -1.0)
        obs = torch.stack([torch.randn(128), leg], dim=1)
        actions = 0.5 * leg[:, None]  # each marked sample stepped with its observed leg
        marked = torch.arange(0, 128, 3)  # both legs
        advantages = torch.randn(128, 1)
        advantages[marked] = sign * (advantages.abs().max() + 1.0)
        with torch.no_grad():
            logp = actor.distribution(obs).log_prob(actions).sum(-1)
        for _ in range(30):
            stats = updater.update(PPOBatch(obs, actions, logp, advantages, torch.zeros(128, 1),
                                            first_steps=marked))
        with torch.no_grad():
            error = (actor.distribution(obs[marked]).mean - actions[marked]).abs().mean().item()
        return error, stats

    cloned, stats = run(2.0, +1.0)
    plain, plain_stats = run(0.0, +1.0)
    assert cloned < 0.5 * plain, (cloned, plain)
    assert "first_step_bc_loss" in stats and "first_step_bc_loss" not in plain_stats
    worse, worse_stats = run(2.0, -1.0)  # worse than expected: nothing to clone
    assert "first_step_bc_loss" not in worse_stats


@pytest.mark.parametrize("antisymmetric", [False, True], ids=["all-noise", "antisymmetric-part"])
def test_actions_sampled_with_a_scaled_noise_are_judged_by_the_scaled_distribution(antisymmetric):
    torch.manual_seed(0)
    actor = Actor(3, 3, ActorConfig(hidden=(16,), init_std=0.3))
    critic = MultiCritic(3, 1, CriticConfig(hidden=(16,)))
    obs = torch.randn(128, 3)
    noise_scale = torch.where(torch.arange(128) % 2 == 0, 0.25, 1.0)
    # a toy mirror: joints 0 and 1 swap sides, joint 2 changes sign
    mirror = SignedPermutation(np.array([1, 0, 2]), np.array([1.0, 1.0, -1.0])) if antisymmetric else None
    with torch.no_grad():
        dist = actor.distribution(obs)
        xi = torch.randn(128, 3)
        if mirror is None:
            noise = noise_scale[:, None] * xi
        else:
            sym = 0.5 * (xi + mirror(xi))
            noise = sym + noise_scale[:, None] * (xi - sym)
        actions = dist.mean + dist.stddev * noise
        logp = behaviour_log_prob(dist, actions, noise_scale, mirror)
        assert torch.allclose(behaviour_log_prob(dist, actions, None, None), dist.log_prob(actions).sum(-1))

    def first_kl(scale: torch.Tensor | None) -> float:
        updater = PPOUpdater(actor, critic, reward_weights=[1.0],
                             config=PPOConfig(epochs=1, minibatch_size=128, actor_lr=1e-6, target_kl=None))
        batch = PPOBatch(obs, actions, logp, torch.randn(128, 1), torch.zeros(128, 1), noise_scale=scale,
                         noise_mirror=mirror)
        return updater.update(batch)["approx_kl"]  # one minibatch: measured before its step

    # the behaviour distribution is the scaled one: the ratio starts at 1 only when the update knows the scale
    assert first_kl(noise_scale) < 1e-6
    assert first_kl(None) > 0.05
