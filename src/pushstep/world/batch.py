"""M independent single-agent worlds stepped on several threads (batched training and evaluation).

The worlds are split into ``shards``; each shard is one scene of isolated agents on a grid (one
MjModel, so every read is one vectorised gather), and the shards step concurrently on a thread pool:
``mj_step1``/``mj_step2`` release the GIL, so two shards use both cores.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import fields

import numpy as np

from pushstep.physics.measures import AgentMeasures
from pushstep.world.layouts import Layout, grid
from pushstep.world.props import Props, wall_ahead
from pushstep.world.push import PushSchedule
from pushstep.world.scene import SceneConfig, build_scene
from pushstep.world.sim import Simulation

GRID_SPACING_M = 6.0
"""Distance between isolated worlds: far beyond reach, with room for a wall 1 m ahead and a fall."""


class BatchedWorlds:
    """``n_worlds`` isolated agents in ``shards`` scenes; arrays are indexed by world 0..M-1."""

    def __init__(self, n_worlds: int, shards: int = 2, wall_distance_m: float | None = None,
                 config: SceneConfig | None = None):
        if n_worlds < 1:
            raise ValueError(f"n_worlds must be at least 1, got {n_worlds}")
        if shards < 1:
            raise ValueError(f"shards must be at least 1, got {shards}")
        shards = min(shards, n_worlds)
        config = config or SceneConfig(record_contacts=False)
        self.bounds = np.linspace(0, n_worlds, shards + 1).round().astype(int)
        self.sims: list[Simulation] = []
        for lo, hi in zip(self.bounds[:-1], self.bounds[1:]):
            layout: Layout = grid(int(hi - lo), spacing=GRID_SPACING_M)
            props = Props()
            if wall_distance_m is not None:
                props = Props(walls=tuple(wall_ahead(wall_distance_m, p, h, width=1.6)
                                          for p, h in zip(layout.positions, layout.headings)))
            scene = build_scene(layout, props, config)
            self.sims.append(Simulation(scene, PushSchedule.none(layout.count)))
        self.n_worlds = n_worlds
        self.pool = ThreadPoolExecutor(max_workers=len(self.sims)) if len(self.sims) > 1 else None

    @property
    def skeleton(self):
        return self.sims[0].scene.skeleton

    def _slices(self):
        return [slice(lo, hi) for lo, hi in zip(self.bounds[:-1], self.bounds[1:])]

    def _map(self, fn):
        if self.pool is None:
            return [fn(0, self.sims[0], self._slices()[0])]
        return list(self.pool.map(lambda args: fn(*args), [(k, s, sl) for k, (s, sl) in
                                                         enumerate(zip(self.sims, self._slices()))]))

    def reset(self) -> None:
        self._map(lambda k, sim, sl: sim.reset())

    def control_step(self, targets: np.ndarray | None = None) -> None:
        """Advance every world one control period with PD targets (M, J) (None: keep targets)."""
        self._map(lambda k, sim, sl: sim.control_step(None if targets is None else targets[sl]))

    def measure(self) -> AgentMeasures:
        parts = [sim.measure() for sim in self.sims]
        return AgentMeasures(**{f.name: np.concatenate([getattr(p, f.name) for p in parts])
                                for f in fields(AgentMeasures)})

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown()
