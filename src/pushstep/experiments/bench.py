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


def bench_timestep(force_N: float = 40.0, seconds: float = 4.0) -> dict:
    """Choose the physics step by measurement: the same PD-hold push trial at 1/240 s and 1/120 s.
    Reports throughput and how far the CoM trajectories of the two differ."""
    from pushstep.world.layouts import single
    from pushstep.world.push import PushSchedule
    rows = {}
    for label, dt in (("1/240", 1 / 240), ("1/120", 1 / 120)):
        scene = build_scene(single(), config=SceneConfig(timestep_s=dt))
        sim = Simulation(scene, PushSchedule.single(0.0, force_N, 1.0, onset_s=1.0))
        sim.reset()
        com, penetration = [], 0.0
        start = time.perf_counter()
        for _ in range(int(seconds * scene.config.control_hz)):
            sim.control_step()
            com.append(sim.measure().com[0].copy())
            if scene.data.ncon:
                penetration = max(penetration, float(-np.min(scene.data.contact.dist[:scene.data.ncon])))
        wall = time.perf_counter() - start
        rows[label] = {"timestep_s": dt, "real_time_factor": scene.time / wall, "com": np.asarray(com),
                       "fell": bool(sim.measure().fallen[0]), "max_penetration_m": penetration}
    difference = np.linalg.norm(rows["1/240"]["com"] - rows["1/120"]["com"], axis=1).max()
    return {"force_N": force_N,
            "speedup_1_120_over_1_240": rows["1/120"]["real_time_factor"] / rows["1/240"]["real_time_factor"],
            "max_com_difference_m": float(difference),
            "rows": [{k: v for k, v in row.items() if k != "com"} | {"label": label} for label, row in rows.items()]}


def bench_batched(worlds: int = 64, seconds: float = 2.0) -> dict:
    """Agent-physics-steps per second of :class:`BatchedWorlds` on one shard vs two threads."""
    from pushstep.world.batch import BatchedWorlds
    rates = {}
    for shards in (1, 2):
        batch = BatchedWorlds(worlds, shards=shards)
        batch.reset()
        steps = max(1, int(seconds * 30))
        start = time.perf_counter()
        for _ in range(steps):
            batch.control_step()
            batch.measure()
        rates[shards] = steps * batch.sims[0].scene.config.substeps * worlds / (time.perf_counter() - start)
        batch.close()
    return {"one_thread_physics_steps_per_s": rates[1], "two_thread_physics_steps_per_s": rates[2],
            "thread_speedup": rates[2] / rates[1]}
