"""Balance measures, vectorised over agents (numpy arrays with a leading agent axis N).

Pure functions take plain arrays; :func:`measure` gathers them all from a scene into one
:class:`AgentMeasures` snapshot, which is what observations, rewards, evaluation and crowd metrics read.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import ConvexHull, QhullError

if TYPE_CHECKING:
    from pushstep.physics.contacts import ContactTable
    from pushstep.world.scene import Scene

GRAVITY = 9.81
FALL_HEAD_HEIGHT_M = 0.9
"""An agent whose head top is below this height (about half its stature) has fallen."""


@dataclass(frozen=True)
class AgentMeasures:
    """Balance state of every agent at one instant."""

    com: np.ndarray
    """(N, 3) centre of mass, m."""
    com_velocity: np.ndarray
    """(N, 3) CoM velocity, m/s."""
    linear_momentum: np.ndarray
    """(N, 3) total linear momentum, kg m/s."""
    angular_momentum: np.ndarray
    """(N, 3) angular momentum about the CoM, kg m^2/s."""
    cop: np.ndarray
    """(N, 3) centre of pressure of the foot-ground contact forces (on the floor); where an agent has
    no foot on the ground it is the CoM's ground projection and ``cop_valid`` is False."""
    cop_valid: np.ndarray
    """(N,) whether the agent has any foot-ground contact force."""
    vertical_ground_force: np.ndarray
    """(N,) sum of the normal forces of foot-ground contacts, N."""
    foot_contact: np.ndarray
    """(N, 2) left/right foot touching the ground."""
    bos_centre: np.ndarray
    """(N, 2) centre of the base of support: the mean of the sole corners of the feet in ground
    contact (one foot: its sole's centre; both: the midpoint of the soles); the midpoint of both soles
    where no foot touches. :func:`base_of_support_centres` gives the exact hull centroid for analysis."""
    kinetic_energy: np.ndarray
    """(N,) kinetic energy of all bodies (translational + rotational), J."""
    heading: np.ndarray
    """(N,) yaw of the pelvis forward axis, radians."""
    head_height: np.ndarray
    """(N,) height of the head-top site, m."""
    foot_position: np.ndarray
    """(N, 2, 3) left/right foot body origins (ankle joints), m."""
    nonfoot_ground_contact: np.ndarray
    """(N,) whether any body other than the feet touches the floor."""

    @property
    def fallen(self) -> np.ndarray:
        return fallen(self.head_height, self.nonfoot_ground_contact)


def centre_of_pressure(points: np.ndarray, normal_force: np.ndarray, owner: np.ndarray,
                       n_agents: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-agent force-weighted mean of contact ``points`` (n, 3) with ``normal_force`` (n,) owned by
    ``owner`` (n,) in 0..N-1. Returns (N, 3) CoP (NaN-free: zero where no force) and (N,) total force."""
    total = np.bincount(owner, weights=normal_force, minlength=n_agents)
    weighted = np.stack([np.bincount(owner, weights=normal_force * points[:, k], minlength=n_agents)
                         for k in range(3)], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cop = np.where(total[:, None] > 0, weighted / np.where(total > 0, total, 1.0)[:, None], 0.0)
    return cop, total


def polygon_centroid(points: np.ndarray) -> np.ndarray:
    """Area centroid of the convex hull of planar ``points`` (k, 2); the mean for degenerate sets."""
    if len(points) >= 3:
        try:
            hull = points[ConvexHull(points).vertices]
        except QhullError:
            return points.mean(axis=0)
        x, y = hull[:, 0], hull[:, 1]
        cross = x * np.roll(y, -1) - np.roll(x, -1) * y
        area = 0.5 * cross.sum()
        if abs(area) > 1e-12:
            return np.array([((x + np.roll(x, -1)) * cross).sum(), ((y + np.roll(y, -1)) * cross).sum()]) / (6 * area)
    return points.mean(axis=0)


def point_in_hull(point: np.ndarray, points: np.ndarray, tolerance: float = 1e-9) -> bool:
    """Whether planar ``point`` lies in the convex hull of ``points`` (k >= 3, non-degenerate)."""
    hull = ConvexHull(points)
    return bool(np.all(hull.equations[:, :2] @ point + hull.equations[:, 2] <= tolerance))


def base_of_support_centres(points: np.ndarray, owner: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """(N, 2) centroid of each agent's support polygon from its foot contact ``points`` (n, 2);
    ``fallback`` (N, 2) where an agent has no contact."""
    centres = fallback.copy()
    order = np.argsort(owner, kind="stable")
    owner_sorted = owner[order]
    splits = np.flatnonzero(np.diff(owner_sorted)) + 1
    for group in np.split(order, splits):
        if len(group):
            centres[owner[group[0]]] = polygon_centroid(points[group])
    return centres


def support_centre(sole_centres: np.ndarray, foot_contact: np.ndarray) -> np.ndarray:
    """(N, 2) centre of the base of support: mean of the sole centres (N, 2 feet, 2) of the feet in
    contact (N, 2); both feet where none is in contact. For flat, equal soles this is the support
    polygon's centroid in single and double support alike."""
    weight = np.where(foot_contact.any(axis=1, keepdims=True), foot_contact, True).astype(float)
    return np.einsum("nf,nfk->nk", weight, sole_centres) / weight.sum(axis=1, keepdims=True)


def kinetic_energy(mass: np.ndarray, inertia: np.ndarray, linear_velocity: np.ndarray,
                   angular_velocity: np.ndarray, orientation: np.ndarray) -> np.ndarray:
    """(N,) kinetic energy from per-body ``mass`` (N, B), principal ``inertia`` (N, B, 3), CoM
    ``linear_velocity`` (N, B, 3), world ``angular_velocity`` (N, B, 3) and inertial-frame
    ``orientation`` matrices (N, B, 3, 3)."""
    omega_local = np.einsum("nbji,nbj->nbi", orientation, angular_velocity)
    rotational = 0.5 * np.sum(inertia * omega_local ** 2, axis=-1)
    translational = 0.5 * mass * np.sum(linear_velocity ** 2, axis=-1)
    return np.sum(rotational + translational, axis=-1)


def heading_from_matrix(rotation: np.ndarray) -> np.ndarray:
    """(N,) yaw of the local x axis of rotation matrices (N, 3, 3)."""
    return np.arctan2(rotation[:, 1, 0], rotation[:, 0, 0])


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def fallen(head_height: np.ndarray, nonfoot_ground_contact: np.ndarray,
           threshold: float = FALL_HEAD_HEIGHT_M) -> np.ndarray:
    return (head_height < threshold) | nonfoot_ground_contact


def foot_sliding_increment(previous: np.ndarray, current: np.ndarray, contact_before: np.ndarray,
                           contact_now: np.ndarray) -> np.ndarray:
    """(N,) horizontal distance travelled by feet that touched the ground both before and now.
    ``previous``/``current`` are (N, 2, 3) foot positions, contacts (N, 2) booleans."""
    travel = np.linalg.norm(current[..., :2] - previous[..., :2], axis=-1)
    return np.sum(travel * (contact_before & contact_now), axis=-1)


def foot_slip_increment(previous: np.ndarray, current: np.ndarray, contact_before: np.ndarray,
                        contact_now: np.ndarray) -> np.ndarray:
    """(N,) slip of feet that touched the ground both before and now: per foot, the smallest horizontal travel
    of its sole corners. ``previous``/``current`` (N, 2, C, 3) sole-corner positions per foot, contacts (N, 2).

    A lower bound on sliding where :func:`foot_sliding_increment` (the ankle's travel) is an upper one: a foot
    rolling onto its toe edge or its heel, or pivoting about a corner, keeps that edge or corner in place while
    its ankle moves; a foot that slides flat moves every corner by the slide."""
    return foot_slip_per_foot(previous, current, contact_before, contact_now).sum(axis=-1)


def foot_slip_per_foot(previous: np.ndarray, current: np.ndarray, contact_before: np.ndarray,
                       contact_now: np.ndarray) -> np.ndarray:
    """(N, 2) :func:`foot_slip_increment` per foot."""
    travel = np.linalg.norm(current[..., :2] - previous[..., :2], axis=-1).min(axis=-1)
    return travel * (contact_before & contact_now)


def slip_by_stance_phase(slip: np.ndarray, contact: np.ndarray, window: int = 2) -> dict[str, np.ndarray]:
    """Split each trial's foot slip by where in its stance it happened: ``landing`` (the first ``window``
    control steps after the foot touched down), ``lifting`` (the last ``window`` steps before it lifted off,
    unless landing), ``standing`` (the rest, also a first stance that began before the trial). ``slip``
    (T, N, 2) per-step slip of each foot (step t: from contact[t] to contact[t + 1]), ``contact`` (T + 1, N, 2).
    Returns (N,) sums per phase; they add up to ``slip.sum((0, 2))``."""
    steps = slip.shape[0]
    if contact.shape[0] != steps + 1:
        raise ValueError(f"contact needs one more step than slip: {contact.shape[0]} vs {steps}")
    since_down = np.full(contact.shape[1:], np.iinfo(np.int64).max // 2, dtype=np.int64)
    landing = np.zeros(slip.shape, bool)
    for t in range(steps):
        since_down = np.where(contact[t + 1] & ~contact[t], 0, since_down + 1)
        landing[t] = since_down <= window
    until_up = np.full(contact.shape[1:], np.iinfo(np.int64).max // 2, dtype=np.int64)
    lifting = np.zeros(slip.shape, bool)
    for t in range(steps - 1, -1, -1):
        lifts = contact[t + 1] & ~contact[t + 2] if t + 2 <= steps else np.zeros_like(contact[0])
        until_up = np.where(lifts, 1, until_up + 1)
        lifting[t] = (until_up <= window) & ~landing[t]
    standing = ~landing & ~lifting
    return {"landing": (slip * landing).sum(axis=(0, 2)), "lifting": (slip * lifting).sum(axis=(0, 2)),
            "standing": (slip * standing).sum(axis=(0, 2))}


def step_onsets(contact: np.ndarray, after: int, min_air: int = 3) -> np.ndarray:
    """(N,) index k of the first contact frame (``contact`` (K, N, 2), frame 0 the start) at which a foot left
    the ground (down at k - 1, up at k) and then stayed up for ``min_air`` frames (k .. k + min_air - 1), with
    k > ``after``; -1 where there is none. A lift-off shorter than ``min_air`` frames (a contact flicker as the
    sole rolls, or a shuffle) is not a step. A lift-off too close to the end to show its air time is not one
    either."""
    contact = np.asarray(contact, bool)
    if min_air < 1:
        raise ValueError(f"min_air must be >= 1, got {min_air}")
    frames = contact.shape[0]
    lift = np.zeros(contact.shape, bool)
    lift[1:] = contact[:-1] & ~contact[1:]
    airborne = np.ones(contact.shape, bool)  # up for min_air frames from k on
    for offset in range(min_air):
        shifted = np.zeros(contact.shape, bool)
        shifted[:frames - offset] = ~contact[offset:]
        airborne &= shifted
    step = (lift & airborne).any(axis=-1)  # (K, N)
    step[:after + 1] = False
    return np.where(step.any(axis=0), step.argmax(axis=0), -1)


def feet_crossed(sole_centres: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """(N,) the left sole centre lies right of the right sole centre, across the body's heading: a crossover
    stance. ``sole_centres`` (N, 2, 2) is (left, right) x (x, y); ``heading`` (N,) the pelvis yaw."""
    left = np.stack([-np.sin(heading), np.cos(heading)], axis=-1)
    return np.einsum("ni,ni->n", sole_centres[:, 0] - sole_centres[:, 1], left) < 0.0


def extrapolated_com(com: np.ndarray, com_velocity: np.ndarray, leg_length: float = 0.93) -> np.ndarray:
    """(N, 2) Hof's extrapolated centre of mass XCoM = CoM + v / omega0, omega0 = sqrt(g / l)."""
    omega0 = np.sqrt(GRAVITY / leg_length)
    return com[:, :2] + com_velocity[:, :2] / omega0


def distance_outside_hull(point: np.ndarray, points: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(N,) horizontal distance from ``point`` (N, 2) to the convex hull of the masked ``points`` (N, K, 2),
    ``mask`` (N, K); 0 inside (boundary included), ``inf`` where no point is masked. Vectorised without Qhull:
    a pair of points is a hull edge when every masked point lies on one side of its line, the point lies outside
    when it is beyond one such edge, and its distance is then the least over the pairs of the distance to their
    segment (exact for a convex polygon, a segment or a single point)."""
    point, points, mask = np.asarray(point, float), np.asarray(points, float), np.asarray(mask, bool)
    i, j = np.triu_indices(mask.shape[1], 1)
    start, edge = points[:, i], points[:, j] - points[:, i]  # (N, P, 2)
    pair_ok = mask[:, i] & mask[:, j]
    length2 = np.sum(edge ** 2, axis=-1)
    along = np.clip(np.einsum("npd,npd->np", point[:, None] - start, edge) / np.maximum(length2, 1e-18), 0.0, 1.0)
    to_segment = np.linalg.norm(point[:, None] - (start + along[..., None] * edge), axis=-1)
    to_point = np.linalg.norm(point[:, None] - points, axis=-1)
    nearest = np.minimum(np.min(np.where(pair_ok, to_segment, np.inf), axis=1),
                         np.min(np.where(mask, to_point, np.inf), axis=1))

    def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]

    scale = np.sqrt(np.maximum(length2, 1e-18))
    side_of_points = cross(points[:, None, :, :] - start[:, :, None, :], edge[:, :, None, :]) / scale[..., None]
    tol = 1e-9
    above = np.all((side_of_points >= -tol) | ~mask[:, None, :], axis=2)
    below = np.all((side_of_points <= tol) | ~mask[:, None, :], axis=2)
    spread = np.any((np.abs(side_of_points) > tol) & mask[:, None, :], axis=2)  # not all on the line
    hull_edge = pair_ok & (above | below) & spread & (length2 > 1e-18)
    side_of_point = cross(point[:, None] - start, edge) / scale
    beyond = np.where(above, side_of_point < -tol, side_of_point > tol)
    flat = ~np.any(hull_edge, axis=1)  # fewer than three points off one line: no interior
    outside = np.any(hull_edge & beyond, axis=1) | (flat & (nearest > tol))
    return np.where(outside, nearest, 0.0)


def body_velocities(cvel: np.ndarray, xipos: np.ndarray, subtree_root_com: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World angular and CoM linear velocities of bodies from MuJoCo's com-based ``cvel`` (..., 6),
    whose linear part is the velocity of the point at the tree root's subtree CoM."""
    omega, v_ref = cvel[..., :3], cvel[..., 3:]
    return omega, v_ref + np.cross(omega, xipos - subtree_root_com)


def measure(scene: "Scene", contacts: "ContactTable") -> AgentMeasures:
    """Snapshot of every agent's balance measures; ``contacts`` must describe the current state."""
    model, data, index, sk = scene.model, scene.data, scene.index, scene.skeleton
    n = scene.n_agents
    com = data.sensordata[index.sensor_com]
    com_velocity = data.sensordata[index.sensor_linvel]
    angular_momentum = data.sensordata[index.sensor_angmom]
    mass = model.body_subtreemass[index.root_body]

    feet = index.body[:, [sk.body_index("left_foot"), sk.body_index("right_foot")]]
    floor = scene.floor_geom
    on_floor = (contacts.geom == floor).any(axis=1) & (contacts.agent.max(axis=1) >= 0)
    agent = contacts.agent.max(axis=1)
    local_body = np.where(contacts.agent[:, 0] >= 0, contacts.body[:, 0], contacts.body[:, 1])
    left, right = sk.body_index("left_foot"), sk.body_index("right_foot")
    is_foot = (local_body == left) | (local_body == right)
    foot_rows = np.flatnonzero(on_floor & is_foot)
    cop, total = centre_of_pressure(contacts.position[foot_rows], contacts.normal_force[foot_rows],
                                    agent[foot_rows], n)
    cop_valid = total > 1e-6
    ground_projection = np.concatenate([com[:, :2], np.zeros((n, 1))], axis=1)
    cop = np.where(cop_valid[:, None], cop, ground_projection)
    foot_contact = np.zeros((n, 2), dtype=bool)
    foot_contact[agent[foot_rows], (local_body[foot_rows] == right).astype(int)] = True
    nonfoot = np.zeros(n, dtype=bool)
    nonfoot[agent[np.flatnonzero(on_floor & ~is_foot)]] = True
    foot_position = data.xpos[feet]
    bos = support_centre(data.site_xpos[index.sole_corners][..., :2].mean(axis=2), foot_contact)

    bodies = index.body
    omega, v_com = body_velocities(data.cvel[bodies], data.xipos[bodies],
                                   data.subtree_com[index.root_body][:, None, :])
    energy = kinetic_energy(model.body_mass[bodies], model.body_inertia[bodies], v_com, omega,
                            data.ximat[bodies].reshape(n, -1, 3, 3))
    heading = heading_from_matrix(data.xmat[index.root_body].reshape(n, 3, 3))
    return AgentMeasures(
        com=com.copy(), com_velocity=com_velocity.copy(), linear_momentum=mass[:, None] * com_velocity,
        angular_momentum=angular_momentum.copy(), cop=cop, cop_valid=cop_valid, vertical_ground_force=total,
        foot_contact=foot_contact, bos_centre=bos, kinetic_energy=energy, heading=heading,
        head_height=data.site_xpos[index.site["head_top"], 2].copy(), foot_position=foot_position.copy(),
        nonfoot_ground_contact=nonfoot)
