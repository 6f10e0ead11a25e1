"""Stepping a scene: PD targets at the control rate, pushes and moving walls at every physics step.

The loop keeps the invariant that ``mj_step1`` has been run for the current state, so positions,
sensors (CoM, momentum) and contacts read after :meth:`Simulation.control_step` describe the state
the agent is in now, at no extra cost. Contact forces are read right after ``mj_step2`` (they act
during the step that has just been taken) and are kept in :attr:`last_contacts`.
"""
from __future__ import annotations

import mujoco
import numpy as np

from pushstep.physics.contacts import ContactLog, ContactTable, contact_table
from pushstep.physics.measures import AgentMeasures, measure
from pushstep.world.push import PUSH_BODY, PUSH_SITE, PushSchedule, push_forces, wrench_at_site
from pushstep.world.scene import Scene


class Simulation:
    """Drives one :class:`Scene` forward. Call :meth:`reset` before the first step."""

    def __init__(self, scene: Scene, pushes: PushSchedule | None = None):
        self.scene = scene
        self.pushes = pushes if pushes is not None else PushSchedule.none(scene.n_agents)
        if self.pushes.count != scene.n_agents:
            raise ValueError(f"push schedule has {self.pushes.count} agents, scene has {scene.n_agents}")
        sk = scene.skeleton
        self._push_body = scene.index.body[:, sk.body_index(PUSH_BODY)]
        self._push_site = scene.index.site[PUSH_SITE]
        self.contact_log = ContactLog(scene)
        self.last_contacts: ContactTable | None = None
        self._next_recolour = 0.0
        self._push_window: tuple[float, float] | None = None
        self._wrench_set = False
        self.applied_impulse = np.zeros((scene.n_agents, 3))
        """Time integral of the push force on each agent so far, N s."""

    def reset(self, qpos: np.ndarray | None = None) -> None:
        self.scene.reset(qpos)
        self.last_contacts = None
        self.contact_log.clear()
        self.applied_impulse[:] = 0.0
        self._push_window = None
        self._wrench_set = False
        self._next_recolour = self.scene.config.recolour_interval_s
        mujoco.mj_step1(self.scene.model, self.scene.data)

    def _pushes_pending(self, t: float) -> bool:
        """Cheap test whether any push window contains ``t`` (skips the vector work in quiet periods)."""
        if self._push_window is None:
            active = self.pushes.force_N > 0
            if not active.any():
                self._push_window = (np.inf, -np.inf)
            else:
                self._push_window = (float(self.pushes.onset_s[active].min()),
                                     float((self.pushes.onset_s + self.pushes.duration_s)[active].max()))
        return self._push_window[0] - 1e-6 <= t < self._push_window[1] + 1e-6

    def pushes_changed(self) -> None:
        """Call after editing the push schedule's arrays in place."""
        self._push_window = None

    def set_targets(self, targets: np.ndarray, agents: np.ndarray | None = None) -> None:
        """PD targets (N, J) in radians, clipped to each joint's range."""
        index = self.scene.index.actuator if agents is None else self.scene.index.actuator[agents]
        low, high = self.scene.skeleton.joint_range.T
        self.scene.data.ctrl[index] = np.clip(targets, low, high)

    def physics_step(self, read_contacts: bool = True) -> None:
        scene, model, data = self.scene, self.scene.model, self.scene.data
        if self._pushes_pending(data.time):
            force = push_forces(self.pushes, data.time, scene.layout.headings)
            force[scene.retired] = 0.0
            wrench = wrench_at_site(force, data.site_xpos[self._push_site], data.xipos[self._push_body])
            data.xfrc_applied[self._push_body] = wrench
            self.applied_impulse += force * model.opt.timestep
            self._wrench_set = True
        elif self._wrench_set:
            data.xfrc_applied[self._push_body] = 0.0
            self._wrench_set = False
        t = data.time
        mujoco.mj_step2(model, data)
        log = scene.config.record_contacts and scene.n_agents > 1
        if read_contacts or log:
            self.last_contacts = contact_table(scene)
            if log:
                self.contact_log.add(self.last_contacts, t, model.opt.timestep)
        scene._place_moving_walls(data.time)
        if scene.n_agents > 1 and data.time >= self._next_recolour:
            scene.recolour()
            self._next_recolour += scene.config.recolour_interval_s
        mujoco.mj_step1(model, data)

    def control_step(self, targets: np.ndarray | None = None) -> None:
        """Optionally set PD targets, then advance one control period."""
        if targets is not None:
            self.set_targets(targets)
        self._push_window = None  # the schedule's arrays may have been edited between control steps
        substeps = self.scene.config.substeps
        for k in range(substeps):
            self.physics_step(read_contacts=k == substeps - 1)

    def measure(self) -> AgentMeasures:
        """Balance measures of the current state (contact forces of the last physics step)."""
        if self.last_contacts is None:
            raise ValueError("measure() needs at least one physics step after reset()")
        return measure(self.scene, self.last_contacts)
