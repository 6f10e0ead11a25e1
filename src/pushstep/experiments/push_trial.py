"""One push on one agent: the trial behind ``pushstep push`` and the demo."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from pushstep.physics.measures import AgentMeasures
from pushstep.world.layouts import single
from pushstep.world.props import Props, wall_ahead
from pushstep.world.push import PushSchedule
from pushstep.world.scene import SceneConfig, build_scene
from pushstep.world.sim import Simulation

Controller = Callable[[Simulation, AgentMeasures], np.ndarray]
"""Maps the simulation and its current measures to PD targets (N, J); None holds the start pose."""


@dataclass(frozen=True)
class PushTrialConfig:
    """One push on a single agent standing in quiet stance."""

    angle_deg: float = 0.0
    """Push direction relative to facing, degrees (0 = from behind)."""
    force_N: float = 100.0
    """Push magnitude, N."""
    duration_s: float = 1.0
    """Push duration, s."""
    onset_s: float = 1.0
    """Push start, s."""
    seconds: float = 5.0
    """Simulated time, s."""
    wall_distance_m: float | None = None
    """Distance of a wall ahead of the agent, or None for no wall."""

    def __post_init__(self) -> None:
        for name in ("angle_deg", "force_N", "duration_s", "onset_s", "seconds"):
            value = float(getattr(self, name))
            if not np.isfinite(value):
                raise ValueError(f"{name.split('_')[0]} must be finite, got {value!r}")
        for name in ("force_N", "duration_s", "onset_s"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name.split('_')[0]} must be non-negative, got {getattr(self, name)!r}")
        if self.seconds <= 0:
            raise ValueError(f"seconds must be positive, got {self.seconds!r}")


def run_push_trial(config: PushTrialConfig, controller: Controller | None = None,
                   video_path: str | Path | None = None) -> dict:
    """Simulate the push; returns the JSON-ready result (see ``pushstep push``)."""
    props = Props(walls=(wall_ahead(config.wall_distance_m),)) if config.wall_distance_m else Props()
    scene = build_scene(single(), props, SceneConfig())
    pushes = PushSchedule.single(config.angle_deg, config.force_N, config.duration_s, config.onset_s)
    sim = Simulation(scene, pushes)
    sim.reset()
    recorder = None
    if video_path is not None:
        from pushstep.io.video import FrameRecorder
        recorder = FrameRecorder(scene.model)
    sim.physics_step()
    measures = sim.measure()
    start = measures.com[0, :2].copy()
    com, com_velocity, times = [], [], []
    contact_before = measures.foot_contact[0].copy()
    lift_offs, fall_time = 0, None
    control_dt = 1.0 / scene.config.control_hz
    for step in range(int(round(config.seconds / control_dt))):
        targets = controller(sim, measures) if controller is not None else None
        sim.control_step(targets)
        measures = sim.measure()
        com.append(measures.com[0].copy())
        com_velocity.append(measures.com_velocity[0].copy())
        times.append(scene.time)
        contact_now = measures.foot_contact[0]
        lift_offs += int(np.sum(contact_before & ~contact_now))
        contact_before = contact_now.copy()
        if fall_time is None and measures.fallen[0]:
            fall_time = scene.time
        if recorder is not None:
            recorder.capture(scene.data)
    com_array = np.asarray(com)
    result = {
        "fell": fall_time is not None,
        "fall_time_s": fall_time,
        "max_com_displacement_m": float(np.linalg.norm(com_array[:, :2] - start, axis=1).max()),
        "impulse_Ns": float(np.linalg.norm(sim.applied_impulse[0])),
        "steps": lift_offs,
        "time_s": times,
        "com": com_array,
        "com_velocity": np.asarray(com_velocity),
        "angle_deg": config.angle_deg, "force_N": config.force_N, "duration_s": config.duration_s,
        "onset_s": config.onset_s, "wall_distance_m": config.wall_distance_m,
    }
    if recorder is not None:
        recorder.save(video_path, fps=scene.config.control_hz)
        recorder.close()
    return result
