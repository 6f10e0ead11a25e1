"""Growing a trained network's input: features added to it start with zero weights.

For ``--init-from`` a run whose observation lacks features this config appends (``env.observe_heading``):
the first layer gets zero input columns for them, its Adam moments zero entries, and the observation
normaliser the identity (mean 0, variance 1). The widened network computes exactly what the old one did
until training moves the new weights. The normaliser's sample count is shared by all features, so after a
long run the appended features keep those unit statistics: fine for bounded features such as a cos/sin pair.
The discriminator's windows grow the same way, by features appended to every frame (``env.disc_heading``):
:func:`widen_window_state`. A critic's output grows by :func:`split_value_head`, one head becoming several
(``split_quality``).
"""
from __future__ import annotations

import copy
from collections.abc import Callable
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
    return _map_moments(optimizer_state, first_layer_shape, lambda value: torch.cat(
        [value, value.new_zeros(value.shape[0], new_dim - value.shape[1])], dim=1))


def _map_moments(optimizer_state: dict[str, Any], shape: tuple[int, ...],
                 change: Callable[[torch.Tensor], torch.Tensor]) -> dict[str, Any]:
    """Copy of an Adam ``state_dict`` whose moments of the one parameter of ``shape`` are replaced by
    ``change(moment)``."""
    out = copy.deepcopy(optimizer_state)
    if not out["state"]:
        return out  # never stepped: no moments to pad
    found = 0
    for moments in out["state"].values():
        if tuple(moments["exp_avg"].shape) != tuple(shape):
            continue
        found += 1
        for key in ("exp_avg", "exp_avg_sq"):
            moments[key] = change(moments[key])
    if found != 1:
        raise ValueError(f"widen: expected one optimiser entry of shape {tuple(shape)}, found {found}")
    return out

def _spread(value: torch.Tensor, window: int, old_frame: int, new_frame: int, fill: float) -> torch.Tensor:
    """``value`` (..., window * old_frame) laid out as (..., window * new_frame): each frame's features first,
    then ``new_frame - old_frame`` entries of ``fill``."""
    head = value.shape[:-1]
    out = value.new_full((*head, window, new_frame), fill)
    out[..., :old_frame] = value.reshape(*head, window, old_frame)
    return out.reshape(*head, window * new_frame)


def widen_window_state(state: dict[str, torch.Tensor], window: int, new_frame: int) -> dict[str, torch.Tensor]:
    """Copy of a :class:`~pushstep.learn.discriminator.Discriminator` ``state_dict`` whose frames grow from
    ``old_frame`` (the first layer's input size / ``window``) to ``new_frame`` features, the new ones appended to
    every frame with zero weights and identity normalisation."""
    weight = state[FIRST_LAYER]
    if weight.shape[1] % window:
        raise ValueError(f"widen: input size {weight.shape[1]} is not {window} frames")
    old_frame = weight.shape[1] // window
    if new_frame < old_frame:
        raise ValueError(f"widen: cannot shrink frames from {old_frame} to {new_frame} features")
    out = dict(state)
    out[FIRST_LAYER] = _spread(weight, window, old_frame, new_frame, 0.0)
    out["input_norm.mean"] = _spread(state["input_norm.mean"], window, old_frame, new_frame, 0.0)
    out["input_norm.var"] = _spread(state["input_norm.var"], window, old_frame, new_frame, 1.0)
    return out


def widen_window_adam_state(optimizer_state: dict[str, Any], first_layer_shape: tuple[int, int], window: int,
                            new_frame: int) -> dict[str, Any]:
    """:func:`widen_adam_state` for :func:`widen_window_state`: the first layer's moments get zeros for the
    features appended to every frame."""
    old_frame = first_layer_shape[1] // window
    return _map_moments(optimizer_state, first_layer_shape,
                                    lambda value: _spread(value, window, old_frame, new_frame, 0.0))


VALUE_HEAD = "value_head"
"""State-dict prefix of :class:`~pushstep.learn.nets.MultiCritic`'s output layer."""


def split_value_head(state: dict[str, torch.Tensor], optimizer_state: dict[str, Any], head: int,
                     copies: int) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """Copies of a ``MultiCritic`` ``state_dict`` and its Adam state in which value head ``head`` becomes
    ``copies`` identical heads in its place (weights, return statistics and moments copied), the other
    heads kept in order: a reward column split into terms starts with each term predicting the whole."""
    weight, bias = state[f"{VALUE_HEAD}.weight"], state[f"{VALUE_HEAD}.bias"]
    if not 0 <= head < weight.shape[0]:
        raise ValueError(f"split_value_head: head {head} out of range for {weight.shape[0]} heads")
    rows = torch.tensor(list(range(head)) + [head] * copies + list(range(head + 1, weight.shape[0])))
    out = dict(state)
    out[f"{VALUE_HEAD}.weight"], out[f"{VALUE_HEAD}.bias"] = weight[rows].clone(), bias[rows].clone()
    for key in ("return_norm.mean", "return_norm.var"):
        out[key] = state[key][rows].clone()
    opt = _map_moments(optimizer_state, tuple(weight.shape), lambda m: m[rows].clone())
    opt = _map_moments(opt, tuple(bias.shape), lambda m: m[rows].clone())
    return out, opt
