"""Growing a trained network's observation: features appended to it start with zero weights.

For ``--init-from`` a run whose observation lacks features this config appends (``env.observe_heading``):
the first layer gets zero input columns for them, its Adam moments zero entries, and the observation
normaliser the identity (mean 0, variance 1). The widened network computes exactly what the old one did
until training moves the new weights. The normaliser's sample count is shared by all features, so after a
long run the appended features keep those unit statistics: fine for bounded features such as a cos/sin pair.
"""
from __future__ import annotations

import copy
from typing import Any

import torch

FIRST_LAYER = "hidden.0.weight"
"""State-dict key of the first layer's weight in :class:`~pushstep.learn.nets.Actor` and ``Critic``."""


def widen_network_state(state: dict[str, torch.Tensor], new_dim: int) -> dict[str, torch.Tensor]:
    """Copy of an actor or critic ``state_dict`` whose observation grows from the first layer's input size to
    ``new_dim`` (appended features)."""
    weight = state[FIRST_LAYER]
    old_dim = weight.shape[1]
    if new_dim < old_dim:
        raise ValueError(f"widen: cannot shrink the observation from {old_dim} to {new_dim}")
    out = dict(state)
    extra = new_dim - old_dim
    out[FIRST_LAYER] = torch.cat([weight, weight.new_zeros(weight.shape[0], extra)], dim=1)
    out["obs_norm.mean"] = torch.cat([state["obs_norm.mean"], state["obs_norm.mean"].new_zeros(extra)])
    out["obs_norm.var"] = torch.cat([state["obs_norm.var"], state["obs_norm.var"].new_ones(extra)])
    return out


def widen_adam_state(optimizer_state: dict[str, Any], first_layer_shape: tuple[int, int], new_dim: int) -> dict[str, Any]:
    """Copy of an Adam ``state_dict`` with the moments of the first layer (the parameter of shape
    ``first_layer_shape``) padded with zeros to ``new_dim`` inputs; learning rates and step counts kept."""
    out = copy.deepcopy(optimizer_state)
    if not out["state"]:
        return out  # never stepped: no moments to pad
    found = 0
    for moments in out["state"].values():
        if tuple(moments["exp_avg"].shape) != tuple(first_layer_shape):
            continue
        found += 1
        for key in ("exp_avg", "exp_avg_sq"):
            value = moments[key]
            moments[key] = torch.cat([value, value.new_zeros(value.shape[0], new_dim - value.shape[1])], dim=1)
    if found != 1:
        raise ValueError(f"widen: expected one optimiser entry of shape {tuple(first_layer_shape)}, found {found}")
    return out
