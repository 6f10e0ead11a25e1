import math

import torch

from pushstep.learn.discriminator import Discriminator, DiscriminatorConfig

torch.set_num_threads(1)


def _windows(batch: int, loc: float) -> torch.Tensor:
    return torch.randn(batch, 5, 3) + loc


def test_discriminator_separates_two_gaussians():
    torch.manual_seed(0)
    disc = Discriminator(3, window=5, config=DiscriminatorConfig(hidden=(64, 32), ensemble=8))
    optimizer = torch.optim.Adam(disc.parameters(), lr=1e-3)
    for _ in range(60):
        real, fake = _windows(128, 0.5), _windows(128, -0.5)
        disc.update_normalizer(real, fake)
        loss, stats = disc.loss(real, fake)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    real, fake = _windows(512, 0.5), _windows(512, -0.5)
    assert disc.reward(real).mean().item() > disc.reward(fake).mean().item() + 0.5
    assert stats["d_real"] > stats["d_fake"]


def test_reward_range_and_gradient_penalty():
    torch.manual_seed(1)
    disc = Discriminator(3, window=5, config=DiscriminatorConfig(hidden=(32,), ensemble=4))
    with torch.no_grad():
        disc.output.weight.mul_(100.0)  # push raw outputs far outside [-1, 1]
    extreme = torch.cat([_windows(64, 0.0) * 50.0, _windows(64, 0.0) * -50.0])
    assert disc(extreme).abs().max().item() > 1.0
    reward = disc.reward(extreme)
    assert reward.shape == (128,)
    assert reward.min().item() >= -1.0 and reward.max().item() <= 1.0

    loss, stats = disc.loss(_windows(32, 1.0), _windows(32, -1.0))
    assert math.isfinite(stats["gp"]) and stats["gp"] >= 0.0
    assert stats["gp"] > 1.0  # a 100x-scaled network has gradients far from norm 1
    hinge_only = stats["hinge"]
    assert math.isclose(loss.item(), hinge_only + 10.0 * stats["gp"], rel_tol=1e-5)


def _train(real_windows, fake_windows, seed: int, steps: int = 300, **config) -> Discriminator:
    """A small discriminator trained on batches drawn from ``real_windows(n)`` and ``fake_windows(n)``."""
    torch.manual_seed(seed)
    disc = Discriminator(3, window=5, config=DiscriminatorConfig(hidden=(64, 32), ensemble=8, **config))
    optimizer = torch.optim.Adam(disc.parameters(), lr=3e-3)
    for _ in range(steps):
        real, fake = real_windows(128), fake_windows(128)
        disc.update_normalizer(real, fake)
        loss, _ = disc.loss(real, fake)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return disc


def _far_apart(calibration: float) -> Discriminator:
    # real and fake far apart: the hinge is satisfied early
    return _train(lambda n: _windows(n, 3.0), lambda n: _windows(n, -3.0), seed=2, calibration_weight=calibration)


def test_calibration_keeps_separable_fakes_at_the_margin():
    fake = _windows(1024, -3.0)
    plain_disc, calibrated_disc = _far_apart(0.0), _far_apart(1.0)
    with torch.no_grad():
        plain, calibrated = plain_disc(fake).mean(-1), calibrated_disc(fake).mean(-1)
    # plain hinge: outputs overshoot the margin and the clamped reward saturates at -1 for nearly every fake
    assert plain.median().item() < -1.5
    # calibrated: the median fake sits at the margin, so a good part of the fakes keeps a graded reward
    assert abs(calibrated.median().item() + 1.0) < 0.25
    assert (calibrated > -0.99).float().mean().item() > 0.25


def _thin_manifold(batch: int, spread: float) -> torch.Tensor:
    """Windows whose first feature is ``spread`` * N(0, 1) (the reference: 0, a feature the clips never vary)."""
    windows = torch.randn(batch, 5, 3)
    windows[..., 0] *= spread
    return windows


def _thin(noise: float) -> Discriminator:
    return _train(lambda n: _thin_manifold(n, 0.0), lambda n: _thin_manifold(n, 0.5), seed=3, instance_noise=noise)


def test_instance_noise_keeps_a_thin_reference_manifold_from_saturating_the_reward():
    fake = _thin_manifold(1024, 0.5)
    plain, noisy = _thin(0.0).reward(fake), _thin(1.0).reward(fake)
    # without noise the discriminator rejects nearly every fake: it only has to notice that feature 0 moves
    assert (plain <= -0.99).float().mean().item() > 0.5
    # with noise the small deviations are not decisive: the reward stays graded and closer to the reference's
    assert (noisy <= -0.99).float().mean().item() < 0.2
    assert noisy.mean().item() > plain.mean().item() + 0.5


def test_widened_discriminator_scores_what_the_old_one_did_whatever_the_new_features():
    from pushstep.learn.widen import FIRST_LAYER, widen_window_adam_state, widen_window_state

    torch.manual_seed(0)
    config = DiscriminatorConfig(hidden=(16, 8), ensemble=4)
    old = Discriminator(6, 5, config)
    old.update_normalizer(torch.randn(40, 5, 6) * 2 + 1, torch.randn(40, 5, 6))
    opt = torch.optim.Adam(old.parameters(), lr=1e-3)
    old(torch.randn(3, 5, 6)).sum().backward()
    opt.step()
    new = Discriminator(8, 5, config)
    new.load_state_dict(widen_window_state(old.state_dict(), 5, 8))
    windows = torch.randn(7, 5, 6)
    extra = torch.randn(7, 5, 2) * 10
    torch.testing.assert_close(new(torch.cat([windows, extra], -1)), old(windows))
    widened = widen_window_adam_state(opt.state_dict(), tuple(old.state_dict()[FIRST_LAYER].shape), 5, 8)
    moments = [m["exp_avg"] for m in widened["state"].values() if m["exp_avg"].shape == (16, 40)]
    assert len(moments) == 1
    per_frame = moments[0].reshape(16, 5, 8)
    assert torch.all(per_frame[..., 6:] == 0) and torch.any(per_frame[..., :6] != 0)
