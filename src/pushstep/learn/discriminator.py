"""ICCGAN-style motion discriminator over short windows of frames, with an ensemble of hinge-loss outputs."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from pushstep.learn.nets import ActivationName, make_activation, make_hidden_layers, make_output_layer, run_mlp
from pushstep.learn.normalizer import RunningNorm


@dataclass
class DiscriminatorConfig:
    """Shape and loss weights of :class:`Discriminator`."""

    hidden: tuple[int, ...] = (256, 128)
    """Widths of the hidden layers (ICCGAN puts a GRU(256) in front; an MLP over the flat window is cheaper)."""
    activation: ActivationName = "relu"
    """Hidden activation."""
    ensemble: int = 32
    """Number of outputs; each is one hinge-loss critic and the reward averages them."""
    gp_weight: float = 10.0
    """Weight of the gradient penalty (lambda_gp)."""
    input_clip: float = 5.0
    """Normalised inputs are clamped to +-input_clip."""
    instance_noise: float = 0.0
    """Std of Gaussian noise added to the normalised real and fake windows in the loss ("instance noise"), not
    to the reward's input. Our generated clips hold some features almost constant (trunk and head roll vary
    by ~0.001 against the policy's ~0.02-0.05) and move without frame-to-frame jitter (second differences
    5.7x smaller than the noisy policy's): a noiseless discriminator separates on those alone and the reward
    saturates at -1. Differences below the noise level stop being decisive. 0 = none (ICCGAN)."""
    calibration_weight: float = 0.0
    """Weight of the margin-overshoot penalty ``mean(relu(D(real) - 1)) + mean(relu(-1 - D(fake)))``. The hinge
    alone leaves outputs beyond the margins free: with a reference set the policy cannot match exactly (our
    generated clips keep the feet exactly parallel to the pelvis), fakes drift to D ~ -3 to -16, the clamped
    reward is -1 for ~95% of them and the imitation term stops telling better motion from worse. The penalty
    holds the outputs at the margins, so most fakes stay inside the graded range. 0 = ICCGAN's plain hinge.
    Measured (README, stage 1): at 1.0 the graded reward pulled a warm-started policy towards the clips' stepping
    (foot lift-offs with no push 1.0 -> 7.6 in 6 s) and cost balance; the shipped config keeps it at 0."""


class Discriminator(nn.Module):
    """Scores windows ``(B, W, F)`` of motion features: high for reference motion, low for the policy's.

    Inputs are flattened to ``W * F`` features and normalised by running statistics that the caller updates
    from both real and fake samples with :meth:`update_normalizer`.
    """

    def __init__(self, frame_dim: int, window: int = 5, config: DiscriminatorConfig | None = None) -> None:
        super().__init__()
        self.config = config = config or DiscriminatorConfig()
        self.frame_dim = frame_dim
        self.window = window
        input_dim = frame_dim * window
        self.input_norm = RunningNorm(input_dim, clip=config.input_clip)
        self.hidden = make_hidden_layers(input_dim, config.hidden)
        self.activation = make_activation(config.activation)
        feature_dim = config.hidden[-1] if config.hidden else input_dim
        self.output = make_output_layer(feature_dim, config.ensemble, gain=1.0)

    def _flatten(self, windows: torch.Tensor) -> torch.Tensor:
        if windows.shape[-2:] != (self.window, self.frame_dim):
            raise ValueError(f"expected windows (B, {self.window}, {self.frame_dim}), got {tuple(windows.shape)}")
        return windows.reshape(*windows.shape[:-2], self.window * self.frame_dim)

    def scores(self, normalised: torch.Tensor) -> torch.Tensor:
        """Ensemble outputs ``(B, E)`` for already-normalised, flattened windows ``(B, W * F)``."""
        return self.output(run_mlp(self.hidden, self.activation, normalised))

    def forward(self, windows: torch.Tensor) -> torch.Tensor:
        """Ensemble outputs ``(B, E)`` for raw windows ``(B, W, F)``."""
        return self.scores(self.input_norm(self._flatten(windows)))

    def update_normalizer(self, real: torch.Tensor, fake: torch.Tensor) -> None:
        """Merge real and fake windows into the input statistics."""
        self.input_norm.update(self._flatten(real))
        self.input_norm.update(self._flatten(fake))

    def loss(self, real: torch.Tensor, fake: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
        """Hinge loss with gradient penalty (and the optional calibration and instance-noise terms of the config).

        ``mean(relu(1 - D(real))) + mean(relu(1 + D(fake))) + gp_weight * mean((|grad D(x_hat)| - 1)^2)``,
        the means running over batch and ensemble. ``x_hat`` interpolates uniformly at random between
        *normalised* real and fake windows (pairs taken in batch order; both batches must have the same size),
        and the penalised ``D`` is the ensemble mean, i.e. the function the reward is built from.

        Returns:
            the differentiable loss and a dict of floats: ``loss``, ``d_real`` and ``d_fake`` (mean outputs),
            ``hinge``, ``gp`` and ``calibration`` (unweighted penalties).
        """
        real_n = self.input_norm(self._flatten(real.detach()))
        fake_n = self.input_norm(self._flatten(fake.detach()))
        if real_n.shape != fake_n.shape:
            raise ValueError("real and fake batches must have the same shape")
        if self.config.instance_noise > 0.0:
            real_n = real_n + self.config.instance_noise * torch.randn_like(real_n)
            fake_n = fake_n + self.config.instance_noise * torch.randn_like(fake_n)
        d_real = self.scores(real_n)
        d_fake = self.scores(fake_n)
        hinge = torch.relu(1.0 - d_real).mean() + torch.relu(1.0 + d_fake).mean()

        alpha = torch.rand(real_n.shape[0], 1, dtype=real_n.dtype, device=real_n.device)
        x_hat = (alpha * real_n + (1.0 - alpha) * fake_n).requires_grad_(True)
        d_hat = self.scores(x_hat).mean(dim=-1)
        (grad,) = torch.autograd.grad(d_hat.sum(), x_hat, create_graph=True)
        gp = (grad.norm(dim=-1) - 1.0).square().mean()

        calibration = torch.relu(d_real - 1.0).mean() + torch.relu(-1.0 - d_fake).mean()
        total = hinge + self.config.gp_weight * gp + self.config.calibration_weight * calibration
        stats = {
            "loss": total.item(),
            "d_real": d_real.mean().item(),
            "d_fake": d_fake.mean().item(),
            "hinge": hinge.item(),
            "gp": gp.item(),
            "calibration": calibration.item(),
        }
        return total, stats

    @torch.no_grad()
    def reward(self, fake: torch.Tensor) -> torch.Tensor:
        """Imitation reward ``(B,)`` in [-1, 1]: every ensemble output clamped to [-1, 1], then averaged."""
        return self(fake).clamp(-1.0, 1.0).mean(dim=-1)
