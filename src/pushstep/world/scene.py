"""Compose any number of humanoids and props into one MuJoCo model (MjSpec), with per-agent index maps.

Every per-agent quantity can be gathered for all agents at once with the integer arrays in
:class:`AgentIndex` (e.g. ``data.qpos[index.qpos]`` is (N, 7 + J)), so no code loops over agents.

Collision filtering: geoms of one agent never collide with each other; agents collide with each other,
the floor and props. Each agent holds one contype bit (a colour, 1..30) and its conaffinity is every
other agent bit plus the prop bit 0. Agents sharing a colour cannot touch, so colours come from a greedy
colouring of the "could touch" graph (pelvis distance below ``interaction_radius_m``), refreshed as
agents move (:meth:`Scene.recolour`).
"""
from __future__ import annotations

import math
from functools import cached_property
from dataclasses import dataclass, field

import mujoco
import numpy as np
from scipy.spatial import cKDTree

from pushstep.body.skeleton import HUMANOID_XML, SITE_NAMES, Skeleton, skeleton
from pushstep.world.layouts import Layout
from pushstep.world.props import MovingWall, Props, Wall

PROP_BIT = 1
AGENT_COLOURS = 30
ALL_AGENT_BITS = ((1 << (AGENT_COLOURS + 1)) - 1) & ~PROP_BIT


@dataclass(frozen=True)
class SceneConfig:
    """Physics settings of a composed scene."""

    timestep_s: float = 1.0 / 120.0
    """Physics step. 1/120 s: pushes stay stable and it doubles throughput over 1/240 (see README)."""
    control_hz: float = 30.0
    """Rate at which PD targets are updated; must divide the physics rate."""
    floor_friction: float = 1.0
    """Sliding friction coefficient of the floor."""
    interaction_radius_m: float = 2.2
    """Pelvis distance below which two agents could touch (two arm spans); used for the colouring."""
    recolour_interval_s: float = 0.5
    """How often the collision colouring is refreshed in multi-agent scenes."""
    record_contacts: bool = True
    """Record inter-agent contact events at every physics step (off for isolated training worlds)."""
    noslip_iterations: int = 0
    """MuJoCo's no-slip post-pass over friction. Soft friction lets feet under a sustained tangential load
    creep (~2 mm/s under the internal stress of a stance off its servo targets); 2 iterations stop that, at
    ~40% more physics time. Off by default (training); worth it for long standing crowds."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.timestep_s) and 0 < self.timestep_s <= 0.02):
            raise ValueError(f"timestep_s must be in (0, 0.02], got {self.timestep_s!r}")
        if not (math.isfinite(self.control_hz) and self.control_hz > 0):
            raise ValueError(f"control_hz must be positive, got {self.control_hz!r}")
        if self.noslip_iterations < 0:
            raise ValueError(f"noslip_iterations must be >= 0, got {self.noslip_iterations!r}")
        ratio = 1.0 / (self.timestep_s * self.control_hz)
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ValueError(f"control_hz {self.control_hz} must divide the physics rate {1 / self.timestep_s:g} Hz")

    @property
    def substeps(self) -> int:
        return int(round(1.0 / (self.timestep_s * self.control_hz)))


@dataclass(frozen=True)
class AgentIndex:
    """Integer index maps from agent-local quantities into the composed model's arrays."""

    qpos: np.ndarray
    """(N, 7 + J) qpos addresses: root position, root quaternion, hinge angles."""
    qvel: np.ndarray
    """(N, 6 + J) dof addresses: root linear, root angular, hinge velocities."""
    actuator: np.ndarray
    """(N, J) actuator ids (same joint order as the skeleton)."""
    body: np.ndarray
    """(N, B) body ids, in skeleton body order (root first)."""
    site: dict[str, np.ndarray]
    """Site name -> (N,) site ids."""
    geom_agent: np.ndarray
    """(ngeom,) owning agent of each geom, -1 for the floor and props."""
    geom_body: np.ndarray
    """(ngeom,) skeleton-local body index of each geom, -1 for the floor and props."""
    geom: np.ndarray
    """(N, G) geom ids of each agent."""
    sensor_com: np.ndarray
    """(N, 3) sensordata addresses of each agent's subtree CoM."""
    sensor_linvel: np.ndarray
    """(N, 3) sensordata addresses of each agent's CoM velocity."""
    sensor_angmom: np.ndarray
    """(N, 3) sensordata addresses of each agent's angular momentum about its CoM."""

    @property
    def root_body(self) -> np.ndarray:
        return self.body[:, 0]

    @cached_property
    def sole_corners(self) -> np.ndarray:
        """(N, 2, 4) site ids of the left/right sole corners."""
        names = [[f"{side}_sole_{corner}" for corner in ("heel_in", "heel_out", "toe_in", "toe_out")]
                 for side in ("left", "right")]
        return np.stack([np.stack([self.site[n] for n in row], axis=1) for row in names], axis=1)


@dataclass
class Scene:
    """A compiled multi-agent world: model, data, index maps, props and the current collision colours."""

    model: mujoco.MjModel
    data: mujoco.MjData
    index: AgentIndex
    layout: Layout
    props: Props
    config: SceneConfig
    skeleton: Skeleton
    floor_geom: int
    moving_wall_mocap: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """Mocap ids of the moving walls, in ``props.moving_walls`` order."""
    colours: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """(N,) current collision colour of each agent (1..30)."""
    retired: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    """(N,) agents taken out of the physics by :meth:`retire` (until their next reset)."""

    def __post_init__(self) -> None:
        if self.retired.shape != (self.n_agents,):
            self.retired = np.zeros(self.n_agents, dtype=bool)

    @property
    def n_agents(self) -> int:
        return self.layout.count

    @property
    def time(self) -> float:
        return float(self.data.time)

    def recolour(self) -> int:
        """Recompute the agents' collision colours from their current pelvis positions; returns the
        number of colours used."""
        pelvis = self.data.xpos[self.index.root_body, :2]
        self.colours = colour_agents(pelvis, self.config.interaction_radius_m)
        self._write_collision_bits()
        return int(self.colours.max(initial=0))

    def _write_collision_bits(self) -> None:
        """contype/conaffinity of every agent geom from the colours; retired agents collide with nothing."""
        bits = (1 << self.colours).astype(np.int64)
        per_geom = np.repeat(bits[:, None], self.index.geom.shape[1], axis=1)
        affinity = (ALL_AGENT_BITS & ~per_geom) | PROP_BIT
        active = ~self.retired[:, None]
        self.model.geom_contype[self.index.geom] = np.where(active, per_geom, 0)
        self.model.geom_conaffinity[self.index.geom] = np.where(active, affinity, 0)

    def retire(self, agents: np.ndarray) -> None:
        """Take ``agents`` out of the physics until their next :meth:`reset`, for agents whose result is final
        (a trial agent that has fallen): their geoms stop colliding and they are put at rest in the neutral
        pose where they are, so they fall freely through the floor. Uniform gravity moves no joint, so nothing
        of theirs can drive the shared solver unstable (a heap of limbs hitting the floor can, and MuJoCo's
        recovery then resets the whole scene)."""
        ids = np.asarray(agents, dtype=int)
        if len(ids) == 0:
            return
        self.retired[ids] = True
        self._write_collision_bits()  # before mj_forward: the contacts it finds are those of the next step
        qpos = neutral_qpos(self.skeleton, self.data.xpos[self.index.root_body[ids], :2], self.layout.headings[ids])
        self.data.qpos[self.index.qpos[ids]] = qpos
        self.data.qvel[self.index.qvel[ids]] = 0.0
        self.data.ctrl[self.index.actuator[ids]] = qpos[:, 7:]
        self.data.xfrc_applied[self.index.body[ids]] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def reinstate(self, agents: np.ndarray) -> None:
        """Undo :meth:`retire` for ``agents`` (a reset does it)."""
        agents = np.asarray(agents, dtype=int)
        if self.retired[agents].any():
            self.retired[agents] = False
            self._write_collision_bits()

    def reset(self, qpos: np.ndarray | None = None, agents: np.ndarray | None = None) -> None:
        """Put ``agents`` (default all) in ``qpos`` (default the neutral pose at their layout
        placement), at rest, PD targets at their joint angles; then refresh derived quantities."""
        ids = np.arange(self.n_agents) if agents is None else np.asarray(agents)
        if qpos is None:
            qpos = neutral_qpos(self.skeleton, self.layout.positions[ids], self.layout.headings[ids])
        self.data.qpos[self.index.qpos[ids]] = qpos
        self.data.qvel[self.index.qvel[ids]] = 0.0
        self.data.ctrl[self.index.actuator[ids]] = qpos[:, 7:]
        self.data.xfrc_applied[self.index.body[ids]] = 0.0
        self.reinstate(ids)
        if agents is None:
            self.data.time = 0.0
            self.data.qacc_warmstart[:] = 0.0
            self._place_moving_walls(0.0)
        mujoco.mj_forward(self.model, self.data)
        if self.n_agents > 1:
            self.recolour()

    def _place_moving_walls(self, t: float) -> None:
        for wall, mocap in zip(self.props.moving_walls, self.moving_wall_mocap):
            point = np.asarray(wall.start_point) + wall.travel(t) * wall.direction()
            self.data.mocap_pos[mocap, :2] = point - 0.5 * wall.thickness * wall.direction()


def colour_agents(positions: np.ndarray, radius: float) -> np.ndarray:
    """Greedy (largest-degree-first) colouring of agents so that any two closer than ``radius`` get
    different colours in 1..30. If the crowd is too dense for 30 colours at ``radius``, the radius
    shrinks (agents that far apart cannot touch anyway unless arms are fully stretched)."""
    n = len(positions)
    if n == 0:
        return np.zeros(0, dtype=int)
    tree = cKDTree(positions)
    while True:
        neighbours = tree.query_ball_point(positions, r=radius)
        order = np.argsort([-len(nb) for nb in neighbours], kind="stable")
        colours = np.zeros(n, dtype=int)
        for agent in order:
            taken = {colours[j] for j in neighbours[agent]}
            colour = 1
            while colour in taken:
                colour += 1
            colours[agent] = colour
        if colours.max() <= AGENT_COLOURS:
            return colours
        radius *= 0.9


def heading_quat(heading: np.ndarray) -> np.ndarray:
    """(N, 4) quaternions (w, x, y, z) of rotations by ``heading`` about +z."""
    half = 0.5 * np.asarray(heading, dtype=float)
    return np.stack([np.cos(half), np.zeros_like(half), np.zeros_like(half), np.sin(half)], axis=-1)


def neutral_qpos(sk: Skeleton, positions: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """(N, 7 + J) neutral standing configurations at planar ``positions`` facing ``headings``."""
    qpos = np.tile(sk.neutral_qpos, (len(positions), 1))
    qpos[:, :2] = positions
    qpos[:, 3:7] = heading_quat(headings)
    return qpos


def _add_wall(spec: mujoco.MjSpec, wall: Wall | MovingWall, name: str, point, mocap: bool):
    normal = wall.direction() if isinstance(wall, MovingWall) else np.asarray(wall.normal, float) / np.linalg.norm(wall.normal)
    yaw = math.atan2(normal[1], normal[0])
    centre = np.asarray(point, float) - 0.5 * wall.thickness * normal
    body = spec.worldbody.add_body(name=name, pos=[centre[0], centre[1], 0.0],
                                   quat=heading_quat(np.array(yaw)).tolist(), mocap=mocap)
    body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX,
                  size=[0.5 * wall.thickness, 0.5 * wall.width, 0.5 * wall.height],
                  pos=[0, 0, 0.5 * wall.height], contype=PROP_BIT, conaffinity=0,
                  rgba=[0.55, 0.6, 0.7, 1.0] if mocap else [0.7, 0.7, 0.72, 1.0])
    return body


def build_scene(layout: Layout, props: Props | None = None, config: SceneConfig | None = None) -> Scene:
    """Compose ``layout.count`` humanoids and ``props`` on a floor into one compiled scene, reset to
    the neutral pose."""
    props = props or Props()
    config = config or SceneConfig()
    if layout.count < 1:
        raise ValueError("agents must be at least 1")
    if not np.all(np.isfinite(layout.positions)) or not np.all(np.isfinite(layout.headings)):
        raise ValueError("layout positions and headings must be finite")
    sk = skeleton()
    spec = mujoco.MjSpec()
    spec.modelname = f"pushstep_{layout.kind}_{layout.count}"
    spec.option.timestep = config.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.noslip_iterations = config.noslip_iterations
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    extent = float(np.abs(layout.positions).max(initial=0.0)) + 10.0
    spec.worldbody.add_light(pos=[0, 0, 6], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    checker = spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                               builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                               rgb1=[0.82, 0.82, 0.8], rgb2=[0.7, 0.7, 0.68], width=256, height=256)
    spec.add_material(name="grid", texrepeat=[1, 1], texuniform=True).textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = checker.name
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[extent, extent, 0.1],
                            contype=PROP_BIT, conaffinity=0, condim=3, material="grid",
                            friction=[config.floor_friction, 0.02, 0.002])
    for k, wall in enumerate(props.walls):
        _add_wall(spec, wall, f"wall{k}", wall.point, mocap=False)
    for k, wall in enumerate(props.moving_walls):
        _add_wall(spec, wall, f"moving_wall{k}", wall.start_point, mocap=True)

    humanoid = mujoco.MjSpec.from_file(str(HUMANOID_XML))
    humanoid.option.timestep = config.timestep_s  # the parent's settings win; matching them avoids a warning
    for i in range(layout.count):
        frame = spec.worldbody.add_frame()
        spec.attach(humanoid.copy(), prefix=f"a{i}/", frame=frame)
        root = f"a{i}/pelvis"
        for kind in ("subtreecom", "subtreelinvel", "subtreeangmom"):
            spec.add_sensor(name=f"a{i}/{kind}", type=getattr(mujoco.mjtSensor, f"mjSENS_{kind.upper()}"),
                            objtype=mujoco.mjtObj.mjOBJ_BODY, objname=root)
    model = spec.compile()
    data = mujoco.MjData(model)
    index = _index_maps(model, sk, layout.count)
    moving = np.array([model.body(f"moving_wall{k}").mocapid[0] for k in range(len(props.moving_walls))], dtype=int)
    scene = Scene(model=model, data=data, index=index, layout=layout, props=props, config=config, skeleton=sk,
                  floor_geom=model.geom("floor").id, moving_wall_mocap=moving)
    scene.colours = np.full(layout.count, 1)
    scene._write_collision_bits()
    scene.reset()
    return scene


def _index_maps(model: mujoco.MjModel, sk: Skeleton, n: int) -> AgentIndex:
    n_joint = sk.dof
    qpos = np.zeros((n, 7 + n_joint), dtype=int)
    qvel = np.zeros((n, 6 + n_joint), dtype=int)
    actuator = np.zeros((n, n_joint), dtype=int)
    body = np.zeros((n, len(sk.body_names)), dtype=int)
    site = {name: np.zeros(n, dtype=int) for name in SITE_NAMES}
    sensors = {kind: np.zeros((n, 3), dtype=int) for kind in ("subtreecom", "subtreelinvel", "subtreeangmom")}
    joint_to_actuator = {int(model.actuator_trnid[a, 0]): a for a in range(model.nu)}
    for i in range(n):
        prefix = f"a{i}/"
        root = model.joint(prefix + "root").id
        qpos[i, :7] = model.jnt_qposadr[root] + np.arange(7)
        qvel[i, :6] = model.jnt_dofadr[root] + np.arange(6)
        for k, name in enumerate(sk.joint_names):
            j = model.joint(prefix + name).id
            qpos[i, 7 + k] = model.jnt_qposadr[j]
            qvel[i, 6 + k] = model.jnt_dofadr[j]
            actuator[i, k] = joint_to_actuator[j]
        body[i] = [model.body(prefix + name).id for name in sk.body_names]
        for name in SITE_NAMES:
            site[name][i] = model.site(prefix + name).id
        for kind in sensors:
            sensors[kind][i] = model.sensor_adr[model.sensor(f"{prefix}{kind}").id] + np.arange(3)
    body_to_local = np.full(model.nbody, -1)
    body_to_agent = np.full(model.nbody, -1)
    body_to_local[body] = np.arange(body.shape[1])[None, :]
    body_to_agent[body] = np.arange(n)[:, None]
    geom_agent = body_to_agent[model.geom_bodyid]
    geom_body = body_to_local[model.geom_bodyid]
    geoms = np.stack([np.flatnonzero(geom_agent == i) for i in range(n)])
    return AgentIndex(qpos=qpos, qvel=qvel, actuator=actuator, body=body, site=site, geom_agent=geom_agent,
                      geom_body=geom_body, geom=geoms, sensor_com=sensors["subtreecom"],
                      sensor_linvel=sensors["subtreelinvel"], sensor_angmom=sensors["subtreeangmom"])
