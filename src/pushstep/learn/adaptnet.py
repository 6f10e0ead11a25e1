"""AdaptNet: adapt a frozen pretrained :class:`Actor` to an extended observation.

Two kinds of trainable additions, all ending in zero-initialised layers so that at initialisation the
adapted policy is exactly the pretrained one:

* latent injection: a trainable copy of the first hidden layer reads ``[obs_normalised, extra_normalised]``;
  its activated output passes a zero-initialised Linear and is added to the frozen first-layer
  pre-activation;
* internal adaptation: every later frozen hidden Linear, and the mean head, gets a parallel
  zero-initialised Linear of the same shape whose output is added before the activation.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.distributions import Normal

from pushstep.learn.nets import Actor, GaussianPolicy
from pushstep.learn.normalizer import RunningNorm


def zero_linear(in_dim: int, out_dim: int) -> nn.Linear:
    """Linear layer with zero weight and bias."""
    layer = nn.Linear(in_dim, out_dim)
    nn.init.zeros_(layer.weight)
    nn.init.zeros_(layer.bias)
    return layer


class AdaptedActor(GaussianPolicy):
    """Pretrained actor (all parameters frozen) plus trainable adapters; observation ``[obs, extra]``.

    The log-std is the frozen actor's, computed from the adapted features, so with a state-independent std
    the exploration noise stays that of the pretrained policy. The frozen observation normaliser is never
    updated; :meth:`update_normalizers` updates only the normaliser of the extra features.
    """

    def __init__(self, base: Actor, extra_dim: int, extra_clip: float = 5.0) -> None:
        super().__init__()
        if not base.hidden:
            raise ValueError("the pretrained actor needs at least one hidden layer")
        self.base = base
        for parameter in base.parameters():
            parameter.requires_grad_(False)
        self.base_obs_dim = base.obs_dim
        self.extra_dim = extra_dim
        self.obs_dim = base.obs_dim + extra_dim
        self.act_dim = base.act_dim
        self.extra_norm = RunningNorm(extra_dim, clip=extra_clip)

        first = base.hidden[0]
        self.injection_input = nn.Linear(self.obs_dim, first.out_features)
        with torch.no_grad():
            # Start from the pretrained first layer for the old inputs; the extra columns keep default init.
            self.injection_input.weight[:, : base.obs_dim].copy_(first.weight)
            self.injection_input.bias.copy_(first.bias)
        self.injection_output = zero_linear(first.out_features, first.out_features)
        self.internal_adapters = nn.ModuleList(
            zero_linear(layer.in_features, layer.out_features) for layer in list(base.hidden)[1:]
        )
        self.mean_adapter = zero_linear(base.mean_head.in_features, base.mean_head.out_features)

    def update_normalizers(self, obs: torch.Tensor) -> None:
        """Update the extra-feature statistics from full observations ``(B, obs_dim)``."""
        self.extra_norm.update(obs[..., self.base_obs_dim :])

    def features(self, obs: torch.Tensor) -> torch.Tensor:
        """Adapted last-hidden-layer features for raw full observations ``(B, obs_dim)``."""
        base = self.base
        act = base.activation
        obs_normalised = base.obs_norm(obs[..., : self.base_obs_dim])
        extra_normalised = self.extra_norm(obs[..., self.base_obs_dim :])
        injected = act(self.injection_input(torch.cat([obs_normalised, extra_normalised], dim=-1)))
        h = act(base.input_layer(obs_normalised) + self.injection_output(injected))
        for k, adapter in enumerate(self.internal_adapters, start=1):
            h = act(base.hidden_layer(k, h) + adapter(h))
        return h

    def distribution(self, obs: torch.Tensor) -> Normal:
        if obs.shape[-1] != self.obs_dim:
            raise ValueError(f"expected observations of width {self.obs_dim}, got {obs.shape[-1]}")
        h = self.features(obs)
        mean = self.base.mean_head(h) + self.mean_adapter(h)
        return Normal(mean, self.base.log_std(h).exp(), validate_args=False)
