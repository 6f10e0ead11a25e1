"""Policy and value networks: a Gaussian MLP actor and a multi-head ("multi-critic") value network.

The actor's hidden layers are exposed (``hidden``, ``activation``, ``features``) so that
:class:`pushstep.learn.adaptnet.AdaptedActor` can wrap a pretrained actor without copying its code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import torch
from torch import nn
from torch.distributions import Normal

from pushstep.learn.normalizer import RunningNorm

ActivationName = Literal["elu", "relu6", "relu"]


def make_activation(name: ActivationName) -> nn.Module:
    """Return the activation module called ``name`` ("elu", "relu6" or "relu")."""
    activations: dict[str, type[nn.Module]] = {"elu": nn.ELU, "relu6": nn.ReLU6, "relu": nn.ReLU}
    if name not in activations:
        raise ValueError(f"unknown activation {name!r}; choose one of {sorted(activations)}")
    return activations[name]()


def make_hidden_layers(in_dim: int, widths: tuple[int, ...]) -> nn.ModuleList:
    """Linear layers ``in_dim -> widths[0] -> ... -> widths[-1]`` (orthogonal init, gain sqrt 2, zero bias)."""
    layers = nn.ModuleList()
    for width in widths:
        layer = nn.Linear(in_dim, width)
        nn.init.orthogonal_(layer.weight, gain=math.sqrt(2.0))
        nn.init.zeros_(layer.bias)
        layers.append(layer)
        in_dim = width
    return layers


def make_output_layer(in_dim: int, out_dim: int, gain: float, bias: float = 0.0) -> nn.Linear:
    """Linear output layer with orthogonal weights of the given gain and a constant bias."""
    layer = nn.Linear(in_dim, out_dim)
    nn.init.orthogonal_(layer.weight, gain=gain)
    nn.init.constant_(layer.bias, bias)
    return layer


def cpu_has_native_bf16() -> bool:
    """Whether this CPU multiplies bfloat16 natively (AVX512-BF16 or AMX). Without it (AVX2 only) oneDNN
    emulates bfloat16 and a 1024 x 1000 x 256 product takes 9 times as long as in float32 (measured in
    session 14), so the ``bf16_*`` options cost speed instead of saving it."""
    return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())


def linear_bf16(layer: nn.Linear, x: torch.Tensor) -> torch.Tensor:
    """``layer(x)`` with the matrix product (forward and weight gradient) in bfloat16 and the result, bias
    and parameters in float32. On CPUs with AVX512-BF16 this halves the cost of the wide observation layer;
    the pre-activations carry a relative error of about 2**-8. ``x`` may already be bfloat16 (a batch cast
    once for many minibatches: the same result)."""
    product = x.to(torch.bfloat16) @ layer.weight.to(torch.bfloat16).t()
    return product.to(layer.bias.dtype) + layer.bias


def run_mlp(layers: nn.ModuleList, activation: nn.Module, x: torch.Tensor, bf16_input_layer: bool = False,
            bf16_hidden_layers: bool = False) -> torch.Tensor:
    """Apply ``activation(layer(x))`` for every layer in turn, the first in bfloat16 if ``bf16_input_layer``,
    the others if ``bf16_hidden_layers``."""
    for k, layer in enumerate(layers):
        x = activation(linear_bf16(layer, x) if (bf16_input_layer if k == 0 else bf16_hidden_layers) else layer(x))
    return x


class GaussianPolicy(nn.Module):
    """Base class of diagonal-Gaussian policies: subclasses implement :meth:`distribution`."""

    def distribution(self, obs: torch.Tensor) -> Normal:
        """Action distribution for raw (unnormalised) observations ``(B, obs_dim)``."""
        raise NotImplementedError

    @torch.no_grad()
    def act(self, obs: torch.Tensor, deterministic: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        """Sample (or take the mean of) the action for ``obs`` without building a graph.

        Returns:
            ``(action (B, act_dim), logp (B,))``, where ``logp`` is the log-density of the returned action
            summed over action dimensions (also for the deterministic mean).
        """
        dist = self.distribution(obs)
        action = dist.mean if deterministic else dist.sample()
        return action, dist.log_prob(action).sum(-1)

    def normalise(self, obs: torch.Tensor) -> torch.Tensor:
        """The network's input for raw observations (here unchanged); with :meth:`distribution_normalised`
        it lets a trainer normalise a batch once for many minibatch passes."""
        return obs

    @property
    def input_dtype(self) -> torch.dtype:
        """The dtype the first layer multiplies in: a trainer may cast a normalised batch to it once."""
        return torch.float32

    def distribution_normalised(self, obs_normalised: torch.Tensor) -> Normal:
        """:meth:`distribution` of inputs already passed through :meth:`normalise`."""
        return self.distribution(obs_normalised)


@dataclass
class ActorConfig:
    """Shape and initialisation of :class:`Actor`."""

    hidden: tuple[int, ...] = (512, 256)
    """Widths of the hidden layers."""
    activation: ActivationName = "elu"
    """Hidden activation: "elu", "relu6" (ICCGAN) or "relu"."""
    state_dependent_std: bool = False
    """If True the log-std is a linear head on the features; otherwise one free parameter per action."""
    init_std: float = 0.05
    """Standard deviation at initialisation (ICCGAN uses about 0.05)."""
    min_std: float = 0.01
    """Lower clamp of the standard deviation (a resumed run may raise it: a floor under the exploration)."""
    max_std: float = 1.0
    """Upper clamp of the standard deviation."""
    obs_clip: float = 5.0
    """Normalised observations are clamped to +-obs_clip."""
    bf16_input_layer: bool = False
    """Compute the first hidden layer's matrix product in bfloat16 (:func:`linear_bf16`), everywhere the actor
    runs (training, evaluation, shipped policy)."""
    bf16_hidden_layers: bool = False
    """Compute the other hidden layers' matrix products in bfloat16 too (as ``bf16_input_layer``)."""


class Actor(GaussianPolicy):
    """Gaussian MLP policy: observation normaliser -> hidden MLP -> action mean and log-std.

    The observation normaliser is not updated by ``forward``; the trainer calls ``actor.obs_norm.update``.
    """

    log_std_param: nn.Parameter | None
    log_std_head: nn.Linear | None

    def __init__(self, obs_dim: int, act_dim: int, config: ActorConfig | None = None) -> None:
        super().__init__()
        self.config = config = config or ActorConfig()
        if not (0.0 < config.min_std <= config.max_std and 0.0 < config.init_std <= config.max_std):
            raise ValueError("need 0 < min_std <= max_std and 0 < init_std <= max_std")
        self.obs_dim = obs_dim
        self.act_dim = act_dim
        self.obs_norm = RunningNorm(obs_dim, clip=config.obs_clip)
        self.hidden = make_hidden_layers(obs_dim, config.hidden)
        self.activation = make_activation(config.activation)
        feature_dim = config.hidden[-1] if config.hidden else obs_dim
        self.mean_head = make_output_layer(feature_dim, act_dim, gain=0.01)
        init_log_std = math.log(config.init_std)
        if config.state_dependent_std:
            self.log_std_head = make_output_layer(feature_dim, act_dim, gain=0.01, bias=init_log_std)
            self.log_std_param = None
        else:
            self.log_std_head = None
            self.log_std_param = nn.Parameter(torch.full((act_dim,), init_log_std))
        self.min_log_std = math.log(config.min_std)
        self.max_log_std = math.log(config.max_std)

    def features(self, obs_normalised: torch.Tensor) -> torch.Tensor:
        """Output of the last hidden layer for already-normalised observations."""
        return run_mlp(self.hidden, self.activation, obs_normalised, self.config.bf16_input_layer,
                       self.config.bf16_hidden_layers)

    def hidden_layer(self, k: int, x: torch.Tensor) -> torch.Tensor:
        """Pre-activation of hidden layer ``k >= 1`` for the previous layer's output ``x``, in this actor's
        precision."""
        layer = self.hidden[k]
        return linear_bf16(layer, x) if self.config.bf16_hidden_layers else layer(x)

    def input_layer(self, obs_normalised: torch.Tensor) -> torch.Tensor:
        """Pre-activation of the first hidden layer (what :meth:`features` computes first)."""
        first = self.hidden[0]
        return linear_bf16(first, obs_normalised) if self.config.bf16_input_layer else first(obs_normalised)

    def log_std(self, features: torch.Tensor) -> torch.Tensor:
        """Clamped log-std ``(B, act_dim)`` for the given features."""
        if self.log_std_head is not None:
            raw = self.log_std_head(features)
        else:
            assert self.log_std_param is not None
            raw = self.log_std_param.expand(*features.shape[:-1], self.act_dim)
        return raw.clamp(self.min_log_std, self.max_log_std)

    def normalise(self, obs: torch.Tensor) -> torch.Tensor:
        return self.obs_norm(obs)

    @property
    def input_dtype(self) -> torch.dtype:
        return torch.bfloat16 if self.config.bf16_input_layer else torch.float32

    def distribution_normalised(self, obs_normalised: torch.Tensor) -> Normal:
        features = self.features(obs_normalised)
        # No argument validation: it costs a third of a small batch's forward pass; the env rejects
        # non-finite actions instead.
        return Normal(self.mean_head(features), self.log_std(features).exp(), validate_args=False)

    def distribution(self, obs: torch.Tensor) -> Normal:
        return self.distribution_normalised(self.obs_norm(obs))


@dataclass
class CriticConfig:
    """Shape of :class:`MultiCritic`."""

    hidden: tuple[int, ...] = (512, 256)
    """Widths of the hidden layers."""
    activation: ActivationName = "elu"
    """Hidden activation: "elu", "relu6" or "relu"."""
    obs_clip: float = 5.0
    """Normalised observations are clamped to +-obs_clip."""
    bf16_input_layer: bool = False
    """Compute the first hidden layer's matrix product in bfloat16 (:func:`linear_bf16`)."""
    bf16_hidden_layers: bool = False
    """Compute the other hidden layers' matrix products in bfloat16 too."""


class MultiCritic(nn.Module):
    """Value network with one head per reward term.

    ``forward`` returns *normalised* values ``(B, K)``; :meth:`value` returns them in reward units. The
    per-column return statistics live in ``return_norm``; :meth:`update_return_stats` updates them and
    rescales the value head so that the denormalised predictions do not jump (PopArt's "preserving outputs").
    While the statistics are never updated they stay (mean 0, std 1), i.e. the critic predicts raw returns.
    """

    def __init__(self, obs_dim: int, num_heads: int, config: CriticConfig | None = None) -> None:
        super().__init__()
        self.config = config = config or CriticConfig()
        self.obs_dim = obs_dim
        self.num_heads = num_heads
        self.obs_norm = RunningNorm(obs_dim, clip=config.obs_clip)
        self.hidden = make_hidden_layers(obs_dim, config.hidden)
        self.activation = make_activation(config.activation)
        feature_dim = config.hidden[-1] if config.hidden else obs_dim
        self.value_head = make_output_layer(feature_dim, num_heads, gain=1.0)
        self.return_norm = RunningNorm(num_heads, clip=math.inf)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Normalised values ``(B, K)`` for raw observations ``(B, obs_dim)``."""
        return self.forward_normalised(self.obs_norm(obs))

    def normalise(self, obs: torch.Tensor) -> torch.Tensor:
        """The hidden layers' input for raw observations (see :meth:`forward_normalised`)."""
        return self.obs_norm(obs)

    @property
    def input_dtype(self) -> torch.dtype:
        """The dtype the first layer multiplies in (see :attr:`GaussianPolicy.input_dtype`)."""
        return torch.bfloat16 if self.config.bf16_input_layer else torch.float32

    def forward_normalised(self, obs_normalised: torch.Tensor) -> torch.Tensor:
        """:meth:`forward` of observations already passed through :meth:`normalise` (float32, or
        :attr:`input_dtype`)."""
        cfg = self.config
        return self.value_head(run_mlp(self.hidden, self.activation, obs_normalised, cfg.bf16_input_layer,
                                       cfg.bf16_hidden_layers))

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """Values ``(B, K)`` in reward units."""
        return self.value_denorm(self(obs))

    def value_denorm(self, normalised_values: torch.Tensor) -> torch.Tensor:
        """Map normalised values ``(..., K)`` to reward units."""
        return self.return_norm.denormalize(normalised_values)

    @torch.no_grad()
    def update_return_stats(self, returns: torch.Tensor) -> None:
        """Merge a batch of returns ``(..., K)`` into ``return_norm`` and rescale the value head to match."""
        old_mean, old_std = self.return_norm.mean.clone(), self.return_norm.std.clone()
        self.return_norm.update(returns)
        new_mean, new_std = self.return_norm.mean, self.return_norm.std
        weight = self.value_head.weight.to(torch.float64) * (old_std / new_std)[:, None]
        bias = (self.value_head.bias.to(torch.float64) * old_std + old_mean - new_mean) / new_std
        self.value_head.weight.copy_(weight.to(self.value_head.weight.dtype))
        self.value_head.bias.copy_(bias.to(self.value_head.bias.dtype))
