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
from pushstep.learn.envs import OBS_FRAMES, lead_leg_stance_offset, low_pass, read_scene, targets_from_actions
from pushstep.learn.inference import FrozenActor
from pushstep.learn.observations import heading_features, observation, yaw_of

SHIPPED = Path(__file__).resolve().parents[3] / "policies" / "pretrain.pt"


def default_policy_path() -> Path | None:
    return SHIPPED if SHIPPED.is_file() else None


def load_controller(path: str | Path, lead_leg: np.ndarray | None = None, seed: int = 0) -> Callable:
    """Controller of the policy in ``path`` (a ``policy.pt`` or training ``checkpoint.pt``). For a policy that
    observes a preferred stepping leg (``observe_lead_leg``): ``lead_leg`` (N,) gives each agent's, +1 left,
    -1 right; without it every agent gets one at random (seeded by ``seed``), like a population."""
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
        if env_config.observe_lead_leg:
            if "lead_leg" not in history:
                legs = (np.random.default_rng(seed).choice([-1.0, 1.0], len(obs)) if lead_leg is None
                        else np.asarray(lead_leg, float))
                if legs.shape != (len(obs),) or not np.all(np.abs(legs) == 1.0):
                    raise ValueError(f"lead_leg: needs one +1 or -1 per agent ({len(obs)}), got {legs!r}")
                history["lead_leg"] = legs
            obs = np.concatenate([obs, history["lead_leg"][:, None].astype(np.float32)], axis=1)
        action = frozen.mean_and_std(torch.from_numpy(obs))[0].numpy()
        shift = env_config.lead_leg_weight_shift_rad
        offset = lead_leg_stance_offset(history["lead_leg"], shift) if shift > 0 else 0.0
        targets = targets_from_actions(action, env_config.action_scale, offset)
        # the training env's low-pass, starting from the targets the scene holds
        previous = history.get("targets")
        if previous is None:
            previous = sim.scene.data.ctrl[sim.scene.index.actuator]
        history["targets"] = low_pass(previous, targets, env_config.action_smoothing)
        return history["targets"]

    return control
