"""Evaluation of a pretrained policy (paper section 4.1): Table 1 metrics, maximum push, Figure 4, video.

Every trial of a grid is one agent of one batched scene. The maximum sustainable push per direction is
found by bisection on the force (pushes of ``bisection_duration_s``), all directions bisected at once.
"""
from __future__ import annotations

import dataclasses
import typing
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pushstep.body.skeleton import skeleton
from pushstep.learn.env_config import EnvConfig
from pushstep.learn.inference import FrozenActor
from pushstep.learn.nets import Actor, ActorConfig
from pushstep.learn.rewards import RewardConfig
from pushstep.learn.trials import grid, run_trials

DEFAULT_POLICY = Path(__file__).resolve().parents[3] / "policies" / "pretrain.pt"
TABLE1_ANGLES = tuple(float(a) for a in np.arange(16) * 22.5)
TABLE1_FORCES = (60.0, 105.0, 150.0, 195.0, 240.0)
TABLE1_DURATIONS = (1.0,)
FIGURE4_FORCES = (60.0, 120.0, 180.0, 240.0)
SYMMETRIC_START_FORCES = (100.0, 120.0, 140.0, 160.0, 180.0, 200.0)


def _dataclass_from(cls: type, values: dict[str, Any]):
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in values:
            continue
        value = values[f.name]
        if hints[f.name] is RewardConfig:
            value = RewardConfig(**value)
        elif isinstance(value, list):
            value = tuple(value)
        kwargs[f.name] = value
    return cls(**kwargs)


def load_policy(path: str | Path) -> tuple[Actor, EnvConfig, dict[str, Any]]:
    """Actor, env config and the saved payload of a ``policy.pt`` or ``checkpoint.pt``."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"policy: {path} does not exist")
    payload = torch.load(path, map_location="cpu", weights_only=False)
    if "actor_config" in payload:
        actor_cfg, env_values = payload["actor_config"], payload["env_config"]
        obs_dim, act_dim = payload["obs_dim"], payload["act_dim"]
    else:  # a training checkpoint
        actor_cfg, env_values = payload["config"]["actor"], payload["config"]["env"]
        obs_dim, act_dim = payload["obs_dim"], payload["act_dim"]
    actor = Actor(obs_dim, act_dim, _dataclass_from(ActorConfig, actor_cfg))
    actor.load_state_dict(payload["actor"])
    actor.eval()
    return actor, _dataclass_from(EnvConfig, env_values), payload


def deterministic(actor: Actor):
    """The mean action of ``actor`` as it is now (a :class:`FrozenActor`: later changes to it are not seen)."""
    frozen = FrozenActor(actor)

    def act(obs: np.ndarray) -> np.ndarray:
        return frozen.mean_and_std(torch.from_numpy(obs))[0].numpy()
    return act


def max_push(policy, env_config: EnvConfig, angles: np.ndarray, duration_s: float, seed: int,
             high_N: float = 500.0, rounds: int = 7) -> tuple[np.ndarray, int]:
    """(A,) largest force (N) each direction survives, by bisection on [0, high_N]; and the number of
    unstable-solver scene resets met on the way (their rounds are invalid; should be 0)."""
    lo = np.zeros(len(angles))
    hi = np.full(len(angles), high_N)
    unstable = 0
    for _ in range(rounds):
        mid = 0.5 * (lo + hi)
        res = run_trials(policy, angles, mid, np.full(len(angles), duration_s), env_config, seed=seed)
        lo = np.where(res.success, mid, lo)
        hi = np.where(res.success, hi, mid)
        unstable += res.unstable_resets
    return lo, unstable


def evaluate(policy_path: str | Path | None = None, seed: int = 0, angles=TABLE1_ANGLES, forces=TABLE1_FORCES,
             durations=TABLE1_DURATIONS, out_dir: str | Path | None = None, torch_threads: int = 2,
             bisection: bool = True) -> dict[str, Any]:
    """Run the trial grid (every angle x force x duration) and the bisection; returns the issue's keys.
    ``bisection=False`` skips the maximum-push search (most of the run time): ``max_push_N`` and
    ``max_push_N_by_angle`` are then None, every other key is as with it."""
    torch.set_num_threads(torch_threads)
    actor, env_config, payload = load_policy(policy_path or DEFAULT_POLICY)
    for name, values in (("angles", angles), ("forces", forces), ("durations", durations)):
        if len(values) == 0 or not np.all(np.isfinite(values)):
            raise ValueError(f"eval: {name} must be a non-empty list of finite numbers")
    if np.any(np.asarray(forces) < 0) or np.any(np.asarray(durations) < 0):
        raise ValueError("eval: forces and durations must be non-negative")
    policy = deterministic(actor)
    a, f, d = grid(angles, forces, durations)
    res = run_trials(policy, a, f, d, env_config, seed=seed, noise=True)
    unique_angles = np.unique(np.asarray(angles, float))
    if bisection:
        best, bisection_unstable = max_push(policy, env_config, unique_angles, float(durations[0]), seed)
    else:
        best, bisection_unstable = None, 0
    small = res.force_N <= 200.0
    result = {
        "trials": int(len(f)),
        "success_rate": float(res.success.mean()),
        "success_rate_le_200N": float(res.success[small].mean()) if small.any() else None,
        "heading_dev_deg": float(res.heading_dev_deg.mean()),
        "foot_sliding_cm": float(res.foot_sliding_cm.mean()),
        "foot_slip_cm": float(res.foot_slip_cm.mean()),  # least-moving sole corner: rolling does not count
        # where in a stance it slips: first two steps after touchdown, last two before lift-off, the rest
        "foot_slip_cm_by_phase": {"landing": float(res.foot_slip_landing_cm.mean()),
                                  "lifting": float(res.foot_slip_lifting_cm.mean()),
                                  "standing": float((res.foot_slip_cm - res.foot_slip_landing_cm
                                                     - res.foot_slip_lifting_cm).mean())},
        "kinetic_energy_J": float(res.kinetic_energy_J.mean()),
        "max_push_N": None if best is None else float(np.median(best)),
        "max_push_N_by_angle": None if best is None else {f"{ang:g}": float(v) for ang, v in zip(unique_angles, best)},
        "samples_trained": int(payload.get("samples", 0)),
        "train_wall_h": float(payload.get("wall_s", 0.0)) / 3600.0,
        "seed": seed,
        "success_by_force": {f"{x:g}": float(res.success[res.force_N == x].mean()) for x in np.unique(res.force_N)},
        "foot_lift_offs_by_force": {f"{x:g}": float(res.lift_offs[res.force_N == x].mean())
                                    for x in np.unique(res.force_N)},
        "crossover_steps_by_force": {f"{x:g}": float(res.crossover_steps[res.force_N == x].mean())
                                     for x in np.unique(res.force_N)},
        # how long a double stance held on after the onset: the XCoM's farthest outside it before the first
        # lift-off (the shipped policy 8-15 cm straight in front, the 3 h ones 33-50 cm), and when that came
        "capture_out_cm_by_force": {f"{x:g}": float(res.capture_out_cm[res.force_N == x].mean())
                                    for x in np.unique(res.force_N)},
        "first_lift_off_s_by_force": {f"{x:g}": _median_or_none(res.first_lift_off_s[res.force_N == x])
                                      for x in np.unique(res.force_N)},
        # the same with a step (a foot up for 0.1 s) in place of any lift-off: a rolling sole's contact flicker
        # counts as a lift-off, so straight behind the 3 h policies' first lift-off came on time, their step not
        "capture_out_step_cm_by_force": {f"{x:g}": float(res.capture_out_step_cm[res.force_N == x].mean())
                                         for x in np.unique(res.force_N)},
        "first_step_s_by_force": {f"{x:g}": _median_or_none(res.first_step_s[res.force_N == x])
                                  for x in np.unique(res.force_N)},
        "first_step_s_by_angle": {f"{a:g}": _median_or_none(res.first_step_s[res.angle_deg == a])
                                  for a in np.unique(res.angle_deg)},
        "unstable_resets": int(res.unstable_resets + bisection_unstable),  # > 0: some results are invalid
        # the Table-1 measures over the recovered trials only: a fall ends a trial turned and slid by the fall
        "heading_dev_deg_recovered": float(res.heading_dev_deg[res.success].mean()) if res.success.any() else None,
        "foot_sliding_cm_recovered": float(res.foot_sliding_cm[res.success].mean()) if res.success.any() else None,
        "heading_dev_deg_recovered_by_force": {f"{x:g}": _mean_or_none(res.heading_dev_deg[res.success & (res.force_N == x)])
                                               for x in np.unique(res.force_N)},
        # the survivors' largest turn on the way: how much of it they turned back by the end
        "heading_peak_deg_recovered_by_force": {f"{x:g}": _mean_or_none(res.heading_peak_deg[res.success & (res.force_N == x)])
                                                for x in np.unique(res.force_N)},
        "foot_sliding_cm_recovered_by_force": {f"{x:g}": _mean_or_none(res.foot_sliding_cm[res.success & (res.force_N == x)])
                                               for x in np.unique(res.force_N)},
        "foot_slip_cm_recovered_by_force": {f"{x:g}": _mean_or_none(res.foot_slip_cm[res.success & (res.force_N == x)])
                                            for x in np.unique(res.force_N)},
        # where the policy turns and falls: per push direction, over every force of the grid
        "heading_dev_deg_by_angle": {f"{x:g}": float(res.heading_dev_deg[res.angle_deg == x].mean())
                                     for x in unique_angles},
        "success_by_angle": {f"{x:g}": float(res.success[res.angle_deg == x].mean()) for x in unique_angles},
    }
    result.update(quiet_stance(policy, env_config, seed))
    result.update(symmetric_start(policy, env_config, seed))
    if out_dir is not None:
        result["figures"] = write_figures(policy, env_config, Path(out_dir), seed)
    return result


def quiet_stance(policy, env_config: EnvConfig, seed: int, seconds: float = 6.0, settle_s: float = 1.0,
                 n_agents: int = 8) -> dict[str, Any]:
    """Standing unpushed (from the noisy neutral stance): foot sliding over ``seconds`` and the mean change of
    the policy's actions per control step after ``settle_s``, overall and for the joint that changes most.
    A still stance slides a few centimetres as it settles and its actions stop changing; a policy that
    oscillates with its servos shows here first."""
    actions: list[np.ndarray] = []

    def recorded(obs: np.ndarray) -> np.ndarray:
        a = np.asarray(policy(obs), dtype=float)
        actions.append(a)
        return a

    zeros = np.zeros(n_agents)
    res = run_trials(recorded, np.linspace(0.0, 360.0, n_agents, endpoint=False), zeros, np.ones(n_agents),
                     env_config, seconds=seconds, seed=seed, noise=True)
    settle = int(round(settle_s * env_config.control_hz))
    rate = np.abs(np.diff(np.asarray(actions)[settle:], axis=0)).mean(axis=(0, 1))  # (joints,)
    worst = int(np.argmax(rate))
    return {"stance_foot_sliding_cm": float(res.foot_sliding_cm.mean()),
            "stance_foot_slip_cm": float(res.foot_slip_cm.mean()),
            "stance_action_rate_rad": float(rate.mean()),
            "stance_action_rate_worst_joint": skeleton().joint_names[worst],
            "stance_action_rate_worst_rad": float(rate[worst]),
            "stance_fell": int((~res.success).sum())}


def symmetric_start(policy, env_config: EnvConfig, seed: int,
                    forces: tuple[float, ...] = SYMMETRIC_START_FORCES) -> dict[str, Any]:
    """Pushed straight from behind (0 deg) and straight in front (180 deg) for 1 s from the neutral stance without
    joint noise, a left-right symmetric state: there a mirror-symmetric policy's mean action is symmetric too, so
    it must break the tie itself (its preferred-leg input, or a symmetric recovery such as a hop on both feet).
    The grid's start noise breaks it for the policy, which hides how often a policy cannot (the 3 h policies of
    sessions 37-39: 0.97-1.00 on the grid off the sagittal line and 0.00-0.07 here; the shipped policy 1.00).
    Returns ``symmetric_start_success_by_angle`` ({"0": rate, "180": rate} over ``forces``) and
    ``symmetric_start_success`` (both)."""
    angles = np.repeat([0.0, 180.0], len(forces))
    pushes = np.tile(np.asarray(forces, float), 2)
    res = run_trials(policy, angles, pushes, np.ones(len(angles)), env_config, seed=seed, noise=False)
    return {"symmetric_start_success_by_angle": {f"{a:g}": float(res.success[angles == a].mean()) for a in (0.0, 180.0)},
            "symmetric_start_success": float(res.success.mean())}


def _mean_or_none(values: np.ndarray) -> float | None:
    return float(values.mean()) if len(values) else None


def _median_or_none(values: np.ndarray) -> float | None:
    """Median of the finite values (NaN marks none), None where there is none."""
    finite = values[np.isfinite(values)]
    return float(np.median(finite)) if len(finite) else None


def _reference_com(angle_deg: float = 0.0, duration_s: float = 1.0) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(force, times, CoM displacement along the push) of the packaged reference clips pushed at ``angle_deg``
    with no wall, of the clip duration nearest ``duration_s``."""
    from importlib import resources

    folder = Path(str(resources.files("pushstep"))) / "data" / "motions"
    out = []
    if not folder.is_dir():
        return out
    from pushstep.motion.clip import clip_kinematics, load_clip

    for path in sorted(folder.glob("*.npz")):
        clip = load_clip(path)
        meta = clip.meta
        if meta.force_N is None:
            continue
        if meta.push_angle_deg is None or abs((meta.push_angle_deg - angle_deg + 180) % 360 - 180) > 1e-6:
            continue
        if meta.wall_distance_m is not None:
            continue
        kin = clip_kinematics(clip)
        com = kin.com - kin.com[0]
        out.append((float(meta.duration_s or 0.0), float(meta.force_N), clip.times - (meta.onset_s or 0.0), com))
    if not out:
        return []
    nearest = min({d for d, *_ in out}, key=lambda d: abs(d - duration_s))
    return [(force, times, com) for d, force, times, com in out if d == nearest]


def write_figures(policy, env_config: EnvConfig, out: Path, seed: int) -> dict[str, str]:
    """Figure 4 (CoM trajectory and velocity for forward pushes, beside reference clips) and an MP4."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pushstep.io.atomic import atomic_write

    out.mkdir(parents=True, exist_ok=True)
    forces = np.array(FIGURE4_FORCES)
    onset = 1.0
    res = run_trials(policy, np.zeros(len(forces)), forces, np.ones(len(forces)), env_config, onset_s=onset, seed=seed)
    t = (np.arange(res.com.shape[0]) + 1) / env_config.control_hz - onset
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(forces)))
    for k, force in enumerate(forces):
        label = f"{force:g} N" + ("" if res.success[k] else " (fell)")
        end = res.fall_step[k] + 1 if res.fall_step[k] >= 0 else len(t)  # drawn until the fall
        ax1.plot(t[:end], res.com[:end, k, 0], color=colours[k], label=label)
        ax2.plot(t[:end], res.com_velocity[:end, k, 0], color=colours[k])
    for force, times, com in _reference_com(0.0):
        k = int(np.argmin(np.abs(forces - force)))
        ax1.plot(times, com[:, 0], "--", color=colours[k], alpha=0.8)
        ax2.plot(times[1:], np.diff(com[:, 0]) * env_config.control_hz, "--", color=colours[k], alpha=0.8)
    ax1.set(xlabel="time since push onset (s)", ylabel="CoM forward displacement (m)", title="CoM trajectory")
    ax2.set(xlabel="time since push onset (s)", ylabel="CoM forward velocity (m/s)", title="CoM velocity")
    ax1.legend(title="push (solid: simulated, dashed: reference)", fontsize=8)
    fig.tight_layout()
    figure = out / "figure4_com.png"
    atomic_write(figure, lambda tmp: fig.savefig(tmp, dpi=120, format="png"), suffix=".png")
    plt.close(fig)
    return {"figure4": str(figure), "video": str(write_video(policy, env_config, out / "pretrain_trials.mp4", seed))}


def write_video(policy, env_config: EnvConfig, path: Path, seed: int,
                trials=((0.0, 120.0), (0.0, 240.0), (90.0, 180.0)), seconds: float = 4.0) -> Path:
    """One MP4 of a few trials, one after another, each followed by a tracking camera."""
    from pushstep.io.video import FrameRecorder

    frames: list[np.ndarray] = []
    for angle, force in trials:
        recorder: list[FrameRecorder] = []

        def capture(env, recorder=recorder):
            scene = env.parts[0].sim.scene
            if not recorder:
                recorder.append(FrameRecorder(scene.model, width=480, height=360, distance=3.5, azimuth=135.0))
            recorder[0].capture(scene.data, lookat=scene.data.subtree_com[scene.index.root_body[0]])

        run_trials(policy, np.array([angle]), np.array([force]), np.array([1.0]), env_config, seconds=seconds,
                   seed=seed, retire_fallen=False, on_step=capture)
        frames.extend(recorder[0].frames)
        last = recorder[0]
        if (angle, force) != tuple(trials[-1]):
            last.close()
    last.frames = frames
    try:
        return last.save(path, fps=env_config.control_hz)
    finally:
        last.close()
