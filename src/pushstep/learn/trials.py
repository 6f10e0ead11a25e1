"""Batched push trials: every (angle, force, duration) combination is one agent of one batched env.

Used by the trainer's probe set and by ``pushstep eval pretrain``; the policy is any function from
observations (N, obs_dim) to actions (N, J).
"""
from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from pushstep.learn.envs import EnvConfig, PushRecoveryEnv
from pushstep.physics.measures import (distance_outside_hull, extrapolated_com, feet_crossed, foot_slip_per_foot,
                                       slip_by_stance_phase, step_onsets)

Policy = Callable[[np.ndarray], np.ndarray]
STEP_AIR_FRAMES = 3
"""A step is a foot off the ground for at least this many control frames (0.1 s at 30 Hz)."""


@dataclass(frozen=True)
class TrialResults:
    """Outcome of N trials (arrays over trials)."""

    angle_deg: np.ndarray
    force_N: np.ndarray
    duration_s: np.ndarray
    success: np.ndarray
    """(N,) no fall until the end of the trial."""
    heading_dev_deg: np.ndarray
    """(N,) absolute heading change from the start at the end of the trial (or at the fall)."""
    heading_peak_deg: np.ndarray
    """(N,) the largest absolute heading change from the start at any control step up to the end (or the fall):
    with ``heading_dev_deg``, how far a push turned the body and how much of that it turned back."""
    foot_sliding_cm: np.ndarray
    """(N,) total horizontal travel of the ankles of feet while they stayed on the ground (rolling onto the toe
    or the heel counts too: an upper bound on sliding; the measure r_foot penalises)."""
    foot_slip_cm: np.ndarray
    """(N,) the same with each foot's least-moving sole corner instead of its ankle
    (:func:`~pushstep.physics.measures.foot_slip_increment`: rolling and pivoting do not count; a lower bound)."""
    foot_slip_landing_cm: np.ndarray
    """(N,) the part of ``foot_slip_cm`` in the first two control steps of a stance (a foot skidding as it
    lands; :func:`~pushstep.physics.measures.slip_by_stance_phase`)."""
    foot_slip_lifting_cm: np.ndarray
    """(N,) the part in the last two control steps before a lift-off (dragged as it unloads)."""
    kinetic_energy_J: np.ndarray
    """(N,) sum over control frames (30 Hz) of the total kinetic energy, from push onset to the end."""
    com: np.ndarray
    """(T, N, 3) CoM relative to the agent's start position, per control step."""
    com_velocity: np.ndarray
    """(T, N, 3) CoM velocity."""
    fall_step: np.ndarray
    """(N,) control step at which the agent fell, -1 where it did not."""
    lift_offs: np.ndarray
    """(N,) times a foot left the ground before the end or the fall (steps, and foot shuffles)."""
    crossover_steps: np.ndarray
    """(N,) foot landings (before the end or the fall) that left the feet crossed across the body's heading."""
    first_lift_off_s: np.ndarray | None = None
    """(N,) seconds from the push's onset to the first foot leaving the ground after it (NaN: none before the end
    or the fall)."""
    capture_out_cm: np.ndarray | None = None
    """(N,) the farthest the capture point (XCoM) got outside the hull of both soles while both feet were down,
    from the onset to that first lift-off (or the end or the fall): how long a stance held on before it stepped
    (:func:`~pushstep.physics.measures.distance_outside_hull`)."""
    first_step_s: np.ndarray | None = None
    """(N,) seconds from the push's onset to the first step after it: a foot leaving the ground and staying up
    for ``STEP_AIR_FRAMES`` control frames (:func:`~pushstep.physics.measures.step_onsets`; NaN: none). Unlike
    ``first_lift_off_s`` a contact flicker of a rolling sole does not count."""
    capture_out_step_cm: np.ndarray | None = None
    """(N,) ``capture_out_cm`` up to the first step instead of the first lift-off."""
    unstable_resets: int = 0
    """Times the solver went unstable and MuJoCo reset a scene (its trials are then invalid; should be 0)."""


def grid(angles: Sequence[float], forces: Sequence[float], durations: Sequence[float]) -> tuple[np.ndarray, ...]:
    combos = np.array(list(itertools.product(angles, forces, durations)), dtype=float).reshape(-1, 3)
    return combos[:, 0], combos[:, 1], combos[:, 2]


def run_trials(policy: Policy, angles: np.ndarray, forces: np.ndarray, durations: np.ndarray,
               env_config: EnvConfig | None = None, onset_s: float = 1.0, seconds: float = 6.0, seed: int = 0,
               wall: bool = False, noise: bool = False, retire_fallen: bool = True,
               on_step: Callable[[PushRecoveryEnv], None] | None = None) -> TrialResults:
    """Run all trials at once (one agent per trial, no auto-reset) and measure them.

    ``retire_fallen``: a fallen agent's result is final, so it is taken out of the physics (it drops through
    the floor): lying in a heap it can otherwise drive the shared solver unstable, and MuJoCo's recovery
    resets every agent of its scene. Off for videos, where the fall is what is shown."""
    n = len(forces)
    base = env_config or EnvConfig()
    scenes = 2 if n % 2 == 0 and n >= 2 else 1
    cfg = replace(base, n_envs=n, n_scenes=scenes, episode_s=seconds + 1.0, reference_start_probability=0.0,
                  heading_limit_deg=0.0)
    env = PushRecoveryEnv(cfg, seed=seed, auto_reset=False)
    pushes = {"angle": np.asarray(angles, float), "force": np.asarray(forces, float),
              "duration": np.asarray(durations, float), "onset": np.full(n, onset_s), "wall": np.full(n, wall)}
    try:
        obs = env.reset(pushes, noise=noise)
        steps = int(round(seconds * cfg.control_hz))
        alive = np.ones(n, dtype=bool)
        fall_step = np.full(n, -1)
        lift_offs = np.zeros(n, dtype=int)
        crossover_steps = np.zeros(n, dtype=int)
        contact = env.state["foot_contact"].copy()
        heading = np.zeros(n)
        heading_peak = np.zeros(n)
        sliding = np.zeros(n)
        slip = np.zeros((steps, n, 2))
        contacts = np.zeros((steps + 1, n, 2), dtype=bool)
        contacts[0] = contact
        corners = env.state["sole_corners"].copy()
        energy = np.zeros(n)
        com, vel = np.zeros((steps, n, 3)), np.zeros((steps, n, 3))
        stance_out = np.zeros((steps + 1, n))  # XCoM outside the two-foot stance, per contact frame after the onset
        for t in range(steps):
            actions = np.asarray(policy(obs), dtype=float)
            actions[~alive] = 0.0  # a fallen agent holds the neutral stance instead of flailing
            obs, _, _, _, info = env.step(actions)
            fallen = info["fallen"]
            fall_step[alive & fallen] = t
            if retire_fallen and (alive & fallen).any():
                env.retire(np.flatnonzero(alive & fallen))
            now = env.state["foot_contact"]
            corners_now = env.state["sole_corners"]
            live = (alive & ~fallen)[:, None]
            slip[t] = np.where(live, foot_slip_per_foot(corners, corners_now, contact, now), 0.0)
            contacts[t + 1] = np.where(live, now, contacts[t])  # held from the fall on: no lift-off at the fall
            corners = corners_now.copy()
            lift_offs += np.sum(contact & ~now, axis=1) * alive
            both_down = alive & ~fallen & now.all(axis=1)
            if (t + 1) / cfg.control_hz > onset_s and both_down.any():
                out = distance_outside_hull(extrapolated_com(env.state["com"], env.state["com_vel"]),
                                            corners_now[..., :2].reshape(n, 8, 2), np.ones((n, 8), bool))
                stance_out[t + 1] = np.where(both_down, out, 0.0)
            landed = np.any(now & ~contact, axis=1)
            crossed = feet_crossed(env.state["sole_centres"], env.state["heading"])
            crossover_steps += landed & crossed & alive
            contact = now.copy()
            alive &= ~fallen
            heading = np.where(alive, info["heading_dev"], heading)
            heading_peak = np.maximum(heading_peak, heading)
            sliding += np.where(alive, info["sliding_m"], 0.0)
            if (t + 1) / cfg.control_hz >= onset_s:
                energy += np.where(alive, info["kinetic_energy"], 0.0)
            com[t], vel[t] = info["com"], info["com_velocity"]
            if on_step is not None:
                on_step(env)
        unstable = env.unstable_resets
    finally:
        env.close()
    phases = slip_by_stance_phase(slip, contacts)
    after = int(np.floor(onset_s * cfg.control_hz + 1e-9))  # the last contact frame at or before the onset
    lift_frame = step_onsets(contacts, after, min_air=1)  # any lift-off
    step_frame = step_onsets(contacts, after, min_air=STEP_AIR_FRAMES)

    def seconds_after_onset(frame: np.ndarray) -> np.ndarray:
        return np.where(frame >= 0, frame / cfg.control_hz - onset_s, np.nan)

    def stance_out_before(frame: np.ndarray) -> np.ndarray:  # the farthest out over the frames before `frame`
        before = np.arange(steps + 1)[:, None] < np.where(frame >= 0, frame, steps + 1)[None, :]
        return np.where(before, stance_out, 0.0).max(axis=0)

    return TrialResults(np.asarray(angles, float), np.asarray(forces, float), np.asarray(durations, float), alive,
                        np.rad2deg(heading), np.rad2deg(heading_peak), 100.0 * sliding, 100.0 * slip.sum(axis=(0, 2)),
                        100.0 * phases["landing"], 100.0 * phases["lifting"], energy, com, vel, fall_step, lift_offs,
                        crossover_steps, first_lift_off_s=seconds_after_onset(lift_frame),
                        capture_out_cm=100.0 * stance_out_before(lift_frame), first_step_s=seconds_after_onset(step_frame),
                        capture_out_step_cm=100.0 * stance_out_before(step_frame),
                        unstable_resets=unstable)
