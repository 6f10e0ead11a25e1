"""Action means and spreads from a fixed snapshot of an :class:`~pushstep.learn.nets.Actor`, for rollouts.

A rollout calls its policy once a control step on a small batch (64 agents), where torch's fixed costs per
call outweigh the products: the float64 normaliser statistics are cast to float32, every bfloat16 layer casts
its float32 weight (a 256 x 900 matrix for the input layer) and each module call dispatches. A
:class:`FrozenActor` does the casts once, when it is taken, then computes the same numbers as
``actor.distribution`` with the same torch operations (bit for bit: tested), without a graph. Take a new one
whenever the actor's parameters or normaliser change: it does not follow them.
"""
from __future__ import annotations

import math

import torch
from torch.nn import functional as F

from pushstep.learn.nets import Actor


class FrozenActor:
    """The action distribution of ``actor`` as it is now: :meth:`mean_and_std` of raw observations."""

    def __init__(self, actor: Actor):
        if type(actor) is not Actor:
            raise ValueError(f"FrozenActor: needs a plain Actor, got {type(actor).__name__}")
        with torch.no_grad():
            norm = actor.obs_norm
            self.obs_mean = norm.mean.to(torch.float32)
            self.obs_std = norm.std.to(torch.float32)
            self.obs_clip = norm.clip
            cfg = actor.config
            self.hidden = []
            for k, layer in enumerate(actor.hidden):
                bf16 = cfg.bf16_input_layer if k == 0 else cfg.bf16_hidden_layers
                weight = layer.weight.detach().to(torch.bfloat16).t() if bf16 else layer.weight.detach().clone()
                self.hidden.append((bf16, weight, layer.bias.detach().clone()))
            self.activation = actor.activation
            self.mean_weight = actor.mean_head.weight.detach().clone()
            self.mean_bias = actor.mean_head.bias.detach().clone()
            self.log_std_range = (actor.min_log_std, actor.max_log_std)
            head = actor.log_std_head
            self.log_std_head = None if head is None else (head.weight.detach().clone(), head.bias.detach().clone())
            self.fixed_log_std = None if actor.log_std_param is None else actor.log_std_param.detach().clone()

    @torch.no_grad()
    def mean_and_std(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and standard deviation ``(B, act_dim)`` each of the action distribution for raw float32
        observations ``(B, obs_dim)``."""
        x = (obs - self.obs_mean) / self.obs_std
        if math.isfinite(self.obs_clip):
            x = x.clamp(-self.obs_clip, self.obs_clip)
        for bf16, weight, bias in self.hidden:
            product = (x.to(torch.bfloat16) @ weight).to(bias.dtype) + bias if bf16 else F.linear(x, weight, bias)
            x = self.activation(product)
        mean = F.linear(x, self.mean_weight, self.mean_bias)
        if self.log_std_head is not None:
            raw = F.linear(x, *self.log_std_head)
        else:
            raw = self.fixed_log_std.expand(*x.shape[:-1], len(self.fixed_log_std))
        return mean, raw.clamp(*self.log_std_range).exp()
