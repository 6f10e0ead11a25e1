"""Contacts of a scene, as vectorised tables, and a log of inter-agent contact events.

Forces are decoded from MuJoCo's pyramidal friction cones without a Python loop over contacts:
for a condim-c contact (c = 3, 4 or 6) with pyramid edge forces e_0..e_{2c-3}, the normal force is
sum(e) and the tangential forces are mu_i (e_2i - e_2i+1), i = 0, 1 (the further pairs are torsional
and rolling friction, torques that the table leaves out). The force in the table is the one geom 1
exerts on geom 2 (MuJoCo's contact normal points from geom 1 to geom 2).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from pushstep.world.scene import Scene

HAND_ON_SHOULDER_RADIUS_M = 0.15
"""A hand touching another agent's upper trunk within this distance of an acromion site is a
hand-on-shoulder contact."""


@dataclass(frozen=True)
class ContactTable:
    """All active contacts at one instant (n rows)."""

    geom: np.ndarray
    """(n, 2) geom ids."""
    agent: np.ndarray
    """(n, 2) owning agent of each geom, -1 for floor/props."""
    body: np.ndarray
    """(n, 2) skeleton-local body index of each geom, -1 for floor/props."""
    position: np.ndarray
    """(n, 3) contact point, world frame."""
    normal: np.ndarray
    """(n, 3) unit normal from geom 1 to geom 2."""
    force: np.ndarray
    """(n, 3) force geom 1 exerts on geom 2, world frame, N."""
    normal_force: np.ndarray
    """(n,) normal force magnitude, N (>= 0)."""

    @property
    def count(self) -> int:
        return len(self.normal_force)


def contact_table(scene: "Scene") -> ContactTable:
    data, index = scene.data, scene.index
    n = data.ncon
    contact = data.contact
    geom = np.asarray(contact.geom[:n], dtype=int).reshape(n, 2)
    address = np.asarray(contact.efc_address[:n], dtype=int)
    dim = np.asarray(contact.dim[:n], dtype=int)
    frame = np.asarray(contact.frame[:n]).reshape(n, 3, 3)
    friction = np.asarray(contact.friction[:n]).reshape(n, 5)
    active = address >= 0
    local = np.zeros((n, 3))
    efc = data.efc_force
    if n:
        safe = np.where(active, address, 0)
        single = dim == 1
        rows = np.where(single, 1, 2 * (dim - 1))  # efc rows of each contact's pyramid
        edges = np.arange(max(int(rows.max()), 4))[None, :]
        # Each contact reads its own rows (condim 1: its one normal force) and zeros past them.
        inside = edges < rows[:, None]
        edge_force = efc[safe[:, None] + np.where(inside, edges, 0)] * inside
        local[:, 0] = edge_force.sum(axis=1)
        local[:, 1] = np.where(single, 0.0, friction[:, 0] * (edge_force[:, 0] - edge_force[:, 1]))
        local[:, 2] = np.where(single, 0.0, friction[:, 1] * (edge_force[:, 2] - edge_force[:, 3]))
        local[~active] = 0.0
    world = np.einsum("nk,nkj->nj", local, frame)
    return ContactTable(
        geom=geom, agent=index.geom_agent[geom], body=index.geom_body[geom],
        position=np.asarray(contact.pos[:n]).reshape(n, 3).copy(), normal=frame[:, 0].copy(),
        force=world, normal_force=np.maximum(local[:, 0], 0.0))


@dataclass
class ContactEvent:
    """One uninterrupted contact between a body of one agent and a body of another agent (or a prop)."""

    agent: int
    """Agent whose body touched."""
    body: str
    """Its body name."""
    other_agent: int
    """The other agent, -1 for a prop (wall, moving wall)."""
    other_body: str
    """The other agent's body name, or the prop's geom name."""
    start_s: float
    """Time of the first step in contact."""
    end_s: float
    """Time at the end of the last step in contact."""
    peak_normal_force_N: float = 0.0
    """Largest summed normal force over the event."""
    impulse_Ns: float = 0.0
    """Time integral of the summed normal force over the event."""
    hand_on_shoulder: bool = False
    """A hand of ``agent`` touched ``other_agent``'s upper trunk near an acromion at some point."""

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class ContactLog:
    """Accumulates :class:`ContactEvent` s from contact tables taken at every physics step."""

    scene: "Scene"
    events: list[ContactEvent] = field(default_factory=list)
    _open: dict[tuple[int, int, int, int], ContactEvent] = field(default_factory=dict)

    def clear(self) -> None:
        self.events.clear()
        self._open.clear()

    def add(self, table: ContactTable, t: float, dt: float) -> None:
        agent, body = table.agent, table.body
        between = (agent[:, 0] != agent[:, 1]) & ((agent[:, 0] >= 0) | (agent[:, 1] >= 0))
        floor = self.scene.floor_geom
        between &= (table.geom[:, 0] != floor) & (table.geom[:, 1] != floor)
        rows = np.flatnonzero(between)
        # Canonical order: the agent with the lower id first, a prop (-1) always second.
        swap = (agent[rows, 0] < 0) | ((agent[rows, 1] >= 0) & (agent[rows, 1] < agent[rows, 0]))
        first = np.where(swap, 1, 0)
        second = 1 - first
        a, ba = agent[rows, first], body[rows, first]
        b = agent[rows, second]
        bb = np.where(b >= 0, body[rows, second], table.geom[rows, second])
        keys = np.stack([a, ba, b, bb], axis=1) if len(rows) else np.zeros((0, 4), dtype=int)
        unique, inverse = np.unique(keys, axis=0, return_inverse=True)
        force = np.bincount(inverse.ravel(), weights=table.normal_force[rows], minlength=len(unique))
        names = self.scene.skeleton.body_names
        seen = set()
        for k, key in enumerate(map(tuple, unique.tolist())):
            seen.add(key)
            event = self._open.get(key)
            if event is None:
                other_name = names[key[3]] if key[2] >= 0 else self.scene.model.geom(key[3]).name
                event = ContactEvent(agent=key[0], body=names[key[1]], other_agent=key[2], other_body=other_name,
                                     start_s=t, end_s=t + dt)
                self._open[key] = event
                self.events.append(event)
            event.end_s = t + dt
            event.peak_normal_force_N = max(event.peak_normal_force_N, float(force[k]))
            event.impulse_Ns += float(force[k]) * dt
            if not event.hand_on_shoulder and key[2] >= 0:
                event.hand_on_shoulder = self._is_hand_on_shoulder(key, table, rows[inverse.ravel() == k])
        for key in [key for key in self._open if key not in seen]:
            del self._open[key]

    def _is_hand_on_shoulder(self, key, table: ContactTable, rows: np.ndarray) -> bool:
        names = self.scene.skeleton.body_names
        hands = (names.index("left_hand"), names.index("right_hand"))
        trunk = names.index("upper_trunk")
        pairs = [(key[0], key[1], key[2], key[3]), (key[2], key[3], key[0], key[1])]
        for toucher, toucher_body, touched, touched_body in pairs:
            if toucher_body in hands and touched_body == trunk:
                sites = self.scene.index.site
                shoulders = self.scene.data.site_xpos[[sites["left_shoulder"][touched], sites["right_shoulder"][touched]]]
                distance = np.linalg.norm(table.position[rows][:, None, :] - shoulders[None], axis=2)
                if distance.min() < HAND_ON_SHOULDER_RADIUS_M:
                    return True
        return False

    def as_dicts(self) -> list[dict]:
        return [event.as_dict() for event in self.events]
