"""A trained pretraining policy as a controller for any :class:`~pushstep.world.sim.Simulation`.

``load_controller(path)(sim, measures) -> targets (N, J)``: keeps the last four frames of every agent's
link states (read from the scene exactly as the training env does) and maps them through the actor's mean
action to PD targets. ``default_policy_path()`` is the shipped policy, or None before one is shipped.
"""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from pushstep.body.skeleton import skeleton
from pushstep.learn.envs import OBS_FRAMES, low_pass, read_scene, targets_from_actions
from pushstep.learn.inference import FrozenActor
from pushstep.learn.observations import heading_features, observation, yaw_of

SHIPPED = Path(__file__).resolve().parents[3] / "policies" / "pretrain.pt"


def default_policy_path() -> Path | None:
    return SHIPPED if SHIPPED.is_file() else None


def load_controller(path: str | Path) -> Callable:
    """Controller of the policy in ``path`` (a ``policy.pt`` or training ``checkpoint.pt``)."""
    from pushstep.experiments.pretrain_eval import load_policy

    actor, env_config, _ = load_policy(path)
    frozen = FrozenActor(actor)
    sk = skeleton()
    feet = [sk.body_index("left_foot"), sk.body_index("right_foot")]
    history: dict[str, np.ndarray] = {}

    def control(sim, measures=None) -> np.ndarray:
        state = read_scene(sim, feet)
        frames = (state["pos"], state["rot"], state["lin_vel"], state["ang_vel"])
        if not history:
            for key, value in zip(("pos", "rot", "lin", "ang"), frames):
                history[key] = np.repeat(value[:, None], OBS_FRAMES, axis=1)
        else:
            for key, value in zip(("pos", "rot", "lin", "ang"), frames):
                history[key] = np.concatenate([history[key][:, 1:], value[:, None]], axis=1)
        obs = observation(history["pos"], history["rot"], history["lin"], history["ang"])
        if env_config.observe_heading:
            heading = yaw_of(state["rot"][:, 0])
            start = history.setdefault("start_heading", heading.copy())  # as in training: the heading at the start
            obs = np.concatenate([obs, heading_features(heading, start)], axis=1)
        action = frozen.mean_and_std(torch.from_numpy(obs))[0].numpy()
        targets = targets_from_actions(action, env_config.action_scale)
        # the training env's low-pass, starting from the targets the scene holds
        previous = history.get("targets")
        if previous is None:
            previous = sim.scene.data.ctrl[sim.scene.index.actuator]
        history["targets"] = low_pass(previous, targets, env_config.action_smoothing)
        return history["targets"]

    return control
