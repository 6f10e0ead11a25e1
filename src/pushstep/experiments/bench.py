"""Throughput benchmarks. Each prints ratios measured in one run, since the machine is shared."""
from __future__ import annotations

import time

import mujoco
import numpy as np

from pushstep.world.layouts import crowd, grid
from pushstep.world.props import MovingWall, Props
from pushstep.world.scene import SceneConfig, build_scene
from pushstep.world.sim import Simulation


def _raw_steps_per_s(model: mujoco.MjModel, data: mujoco.MjData, steps: int) -> float:
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return steps / (time.perf_counter() - start)


def bench_physics(agents: int = 64, seconds: float = 2.0, repeats: int = 3) -> dict:
    """Agent-physics-steps per second: bare ``mj_step`` vs our Simulation (pushes, contact table and
    all balance measures every control step) on the same model, interleaved ``repeats`` times."""
    if agents < 1:
        raise ValueError(f"agents must be at least 1, got {agents}")
    config = SceneConfig(record_contacts=False)
    scene = build_scene(grid(agents), config=config)
    sim = Simulation(scene)
    control_steps = max(1, int(seconds * config.control_hz))
    raw, env = [], []
    for _ in range(repeats):
        sim.reset()
        raw.append(_raw_steps_per_s(scene.model, scene.data, control_steps * config.substeps) * agents)
        sim.reset()
        start = time.perf_counter()
        for _ in range(control_steps):
            sim.control_step()
            sim.measure()
        env.append(control_steps * config.substeps * agents / (time.perf_counter() - start))
    raw_rate, env_rate = float(np.median(raw)), float(np.median(env))
    return {"agents": agents, "timestep_s": config.timestep_s, "substeps": config.substeps,
            "raw_physics_steps_per_s": raw_rate, "env_physics_steps_per_s": env_rate,
            "ratio": env_rate / raw_rate}


def crowd_scene(agents: int, density: float = 2.5, wall_speed: float = 0.5, seed: int = 0):
    """A crowd at ``density`` with a moving wall starting 0.3 m behind its rear (-x) edge, moving +x."""
    layout = crowd(agents, density=density, seed=seed)
    rear = float(layout.positions[:, 0].min()) - 0.45
    depth = float(np.ptp(layout.positions[:, 1])) + 2.0
    wall = MovingWall(start_point=(rear, 0.0), normal=(1.0, 0.0), speed_times=(0.0, 0.3),
                      speed_values=(0.0, wall_speed), width=depth)
    return build_scene(layout, Props(moving_walls=(wall,)), SceneConfig())


def bench_crowd(agent_counts: list[int], seconds: float = 1.0, density: float = 2.5) -> dict:
    """Real-time factor and cost per agent-step of crowds under PD hold pushed by a moving wall."""
    rows = []
    for agents in agent_counts:
        if agents < 1:
            raise ValueError(f"agents must be at least 1, got {agents}")
        scene = crowd_scene(agents, density)
        sim = Simulation(scene)
        sim.reset()
        control_steps = max(1, int(seconds * scene.config.control_hz))
        contacts = []
        start = time.perf_counter()
        for _ in range(control_steps):
            sim.control_step()
            contacts.append(scene.data.ncon)
        wall = time.perf_counter() - start
        physics_steps = control_steps * scene.config.substeps
        rows.append({"agents": agents, "real_time_factor": scene.time / wall,
                     "us_per_agent_step": wall / (physics_steps * agents) * 1e6,
                     "contacts": float(np.mean(contacts)), "contact_events": len(sim.contact_log.events),
                     "colours": int(scene.colours.max())})
    return {"density_per_m2": density, "seconds": seconds, "rows": rows}
