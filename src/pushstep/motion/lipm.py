"""Balance recovery of a pushed linear inverted pendulum (LIPM) with ankle-strategy CoP limits and
stepping placed beyond the extrapolated centre of mass (XCoM, Hof et al. 2010).

The horizontal CoM obeys ``x'' = omega0^2 (x - p) + F / m`` with the CoP ``p`` confined to the base
of support. The CoP follows a capture-point controller ``p* = xi + k (xi - c)`` (``xi = x + v /
omega0``) through a first-order lag, after a reaction delay. When the XCoM leaves the base of support
a step is planned: weight shifts to the stance foot, the swing foot lifts no earlier than
``step_onset_min_s`` after push onset and lands ``xcom_offset_m`` beyond the XCoM at touchdown (found
by simulating the single-support phase ahead). A closing step then brings the feet together again.
Every event happens on a frame boundary so that sampled clips see exact touchdowns.

Sustained pushes (0.7-1.3 s): once felt (after the reaction delay) the CoP command leads by
``F / (m omega0^2)``, i.e. the body leans into the push; a step placed while the push still acts lands
further along by the XCoM drift the rest of the push will cause; steps follow one another, alternating
feet, while the XCoM keeps leaving the support or the body has carried a foot out of its hip's reach
(``follow_reach_m``: walking with the push), and the closing step waits until the push has ended.
A plan whose pendulum is not back at rest when the clip ends is marked ``captured = False``.

Strong sideways pushes: a trailing foot whose target lies across the stance foot crosses over and lands past
it (``BalanceConfig.crossover``), so that each step of a sideways recovery gains ground.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

GRAVITY = 9.81
CAPTURED_SPEED = 0.05
"""CoM speed (m/s) below which the pendulum counts as back at rest when the clip ends."""
# Sole rectangle of our foot, relative to the sole centre (x forward, y left), from humanoid.xml.
FOOT_HALF_LENGTH = 0.133
FOOT_HALF_WIDTH = 0.048


@dataclass(frozen=True)
class BalanceConfig:
    """Parameters of the pendulum, the CoP controller and the step planner."""

    mass_kg: float = 72.03
    """Body mass (the humanoid's)."""
    com_height_m: float = 0.961
    """Pendulum length l in omega0 = sqrt(g / l): the CoM height in quiet stance."""
    sample_hz: float = 300.0
    """Integration rate; must be a multiple of the frame rate."""
    fps: float = 30.0
    """Frame rate that events are aligned to."""
    reaction_delay_s: float = 0.10
    """Latency before the CoP reacts to the push."""
    cop_lag_s: float = 0.08
    """Time constant of the CoP following its command (ankle torque build-up)."""
    cop_margin_m: float = 0.01
    """The CoP stays this far inside the sole edges."""
    capture_gain: float = 1.0
    """k in p* = xi + k (xi - c): how fast the XCoM is driven back to the target c."""
    toe_margin_m: float = 0.07
    """The CoP stays this far behind the toe tips (the toes bear little load: the functional base of
    support ends near the metatarsal heads)."""
    step_trigger_margin_m: float = 0.0
    """A step is decided once the XCoM is this far outside the functional base of support (where the
    CoP can be)."""
    preswing_s: float = 0.05
    """Minimum weight-shift time between the step decision and lift-off."""
    step_onset_min_s: float = 0.30
    """Earliest lift-off after push onset (humans need >= ~0.3 s to start a step)."""
    swing_s: float = 0.33
    """Swing duration of a recovery step."""
    lateral_swing_s: float = 0.20
    """Swing duration of a purely sideways recovery step (quick side-steps; blended by the push's
    sideways component)."""
    closing_swing_s: float = 0.43
    """Swing duration of the closing step that brings the feet together."""
    xcom_offset_m: float = 0.05
    """Distance b the stepping foot's sole centre lands beyond the XCoM along the push (Hof: ~constant)."""
    xcom_offset_lateral_m: float = 0.03
    """Across the push, the sole centre lands this far beyond the XCoM when the XCoM left the foot's lane."""
    max_step_m: float = 1.2
    """Largest displacement of a stepping foot (a stride: when walking with a push, a foot passes the other;
    synth v3's 0.85 m kept a trailing foot from passing the leading one by more than a few centimetres)."""
    max_backward_step_m: float = 0.85
    """Largest displacement of a foot stepping straight back (backward strides are shorter; in between, the
    limit is interpolated by the step's backward share)."""
    max_width_m: float = 0.70
    """Largest lateral distance between the two sole centres."""
    max_reach_m: float = 0.55
    """Largest horizontal distance from a hip to its landing sole centre (leg length ~0.93 m)."""
    follow_reach_m: float = 0.45
    """While the push lasts, a foot this far (horizontally) from its hip steps after the body."""
    hip_half_width_m: float = 0.09
    """Lateral offset of each hip from the CoM."""
    min_width_m: float = 0.13
    """Smallest lateral distance between the two sole centres (feet must not overlap)."""
    stance_width_m: float = 0.18
    """Lateral distance between the sole centres in quiet stance."""
    crossover: bool = True
    """A trailing foot whose target lies across the stance foot may cross over (in front; behind when the push
    has a backward component) instead of stopping beside it: under strong sideways pushes people alternate
    side-steps and crossover steps (Maki and McIlroy 1997), so that every step, not every other, gains ground."""
    crossover_ahead_m: float = 0.10
    """Smallest fore-aft distance of a crossed sole centre from the stance sole centre (ahead of it; behind it
    when the push has a backward component)."""
    crossover_clearance_m: float = 0.02
    """A foot crosses only to land this far past the stance sole's edge (the soles must not overlap)."""
    max_crossover_m: float = 0.25
    """Furthest a crossed sole centre lands beyond the stance sole centre, across it."""
    max_recovery_steps: int = 6
    """Recovery steps allowed before the closing step (a sustained push is followed with several steps)."""
    settle_xcom_m: float = 0.06
    """Before the closing step the XCoM must be this close to the leading foot's target."""
    settle_min_s: float = 0.10
    """Minimum double-support time after a recovery step."""
    settle_max_s: float = 1.0
    """Give up waiting for the XCoM to settle after this long and close anyway."""
    final_hold_s: float = 1.6
    """Quiet stance after the last touchdown."""
    no_step_hold_s: float = 2.8
    """Clip length after push onset when no step is needed."""
    com_rest_offset: tuple[float, float] = (-0.055, 0.0)
    """CoM target relative to the midpoint of the sole centres in quiet stance."""
    com_foot_offset: tuple[float, float] = (-0.04, 0.0)
    """CoM target relative to a single foot's sole centre before the closing step."""

    @property
    def omega0(self) -> float:
        return math.sqrt(GRAVITY / self.com_height_m)


@dataclass
class Step:
    """One step of the plan (times on frame boundaries)."""

    foot: int
    """0 = left, 1 = right."""
    t_lift: float
    """Lift-off time, s."""
    t_land: float
    """Touchdown time, s."""
    start: np.ndarray
    """(2,) sole centre at lift-off."""
    end: np.ndarray
    """(2,) sole centre at touchdown."""
    kind: str
    """``recovery`` or ``closing``."""
    xcom_at_land: np.ndarray = field(default_factory=lambda: np.zeros(2))
    """(2,) XCoM at touchdown."""

    def to_dict(self) -> dict:
        return {"foot": ["left", "right"][self.foot], "t_lift": self.t_lift, "t_land": self.t_land,
                "start": self.start.tolist(), "end": self.end.tolist(), "kind": self.kind,
                "xcom_at_land": self.xcom_at_land.tolist()}


@dataclass
class BalanceTrajectory:
    """Dense result of :func:`simulate_push` (N samples at ``sample_hz``)."""

    t: np.ndarray
    """(N,) sample times, s."""
    com: np.ndarray
    """(N, 2) horizontal CoM."""
    com_vel: np.ndarray
    """(N, 2) CoM velocity."""
    com_acc: np.ndarray
    """(N, 2) CoM acceleration."""
    cop: np.ndarray
    """(N, 2) centre of pressure."""
    force: np.ndarray
    """(N, 2) push force, N."""
    steps: list[Step]
    """Planned steps in time order."""
    feet_rest: np.ndarray
    """(2, 2) sole centres in quiet stance before the push."""
    captured: bool = True
    """The pendulum came back to quiet stance (False: the steps allowed could not stop it; such a plan is no
    recovery and must not become a clip)."""


def foot_corners(centre: np.ndarray, shrink: float = 0.0, toe_shrink: float | None = None) -> np.ndarray:
    """Corners of a sole (facing +x) shrunk by ``shrink``, and at the toes by ``toe_shrink``."""
    front = FOOT_HALF_LENGTH - (shrink if toe_shrink is None else toe_shrink)
    back, hy = -(FOOT_HALF_LENGTH - shrink), FOOT_HALF_WIDTH - shrink
    return np.asarray(centre) + np.array([[front, hy], [back, hy], [back, -hy], [front, -hy]])


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise hull (Andrew's monotone chain) of (K, 2) points."""
    pts = sorted(map(tuple, np.asarray(points, dtype=float)))

    def half(seq):
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def signed_distance(point: np.ndarray, hull: np.ndarray) -> float:
    """Distance from ``point`` to the hull boundary: positive outside, negative inside."""
    edges = np.roll(hull, -1, axis=0) - hull
    rel = point - hull
    seg = np.clip(np.einsum("ij,ij->i", rel, edges) / np.einsum("ij,ij->i", edges, edges), 0.0, 1.0)
    dist = np.linalg.norm(rel - seg[:, None] * edges, axis=1).min()
    inside = np.all(edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0] >= 0)
    return -dist if inside else dist


def project(point: np.ndarray, hull: np.ndarray) -> np.ndarray:
    """Closest point of the convex polygon ``hull`` to ``point``."""
    edges = np.roll(hull, -1, axis=0) - hull
    rel = point - hull
    if np.all(edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0] >= 0):
        return point
    seg = np.clip(np.einsum("ij,ij->i", rel, edges) / np.einsum("ij,ij->i", edges, edges), 0.0, 1.0)
    cand = hull + seg[:, None] * edges
    return cand[np.argmin(np.linalg.norm(cand - point, axis=1))]


def support_hull(feet: np.ndarray, contact: tuple[int, ...], shrink: float = 0.0,
                 toe_shrink: float | None = None) -> np.ndarray:
    return convex_hull(np.concatenate([foot_corners(feet[i], shrink, toe_shrink) for i in contact]))


def push_profile(t: np.ndarray, onset: float, duration: float, ramp: float = 0.05) -> np.ndarray:
    """Unit push envelope: raised-cosine ramps of ``ramp`` s centred on onset and offset, so that the
    integral is exactly ``duration``."""
    t = np.asarray(t, dtype=float)
    up = np.clip((t - onset + ramp / 2) / ramp, 0.0, 1.0)
    down = np.clip((onset + duration + ramp / 2 - t) / ramp, 0.0, 1.0)
    return 0.5 * (1 - np.cos(np.pi * np.minimum(up, down)))


class _Pendulum:
    """Integrator state and one-sample update; copied for look-ahead."""

    def __init__(self, cfg: BalanceConfig, x: np.ndarray):
        self.cfg = cfg
        self.x = x.copy()
        self.v = np.zeros(2)
        self.p = x.copy()
        self.a = np.zeros(2)

    def copy(self) -> "_Pendulum":
        other = _Pendulum(self.cfg, self.x)
        other.v, other.p, other.a = self.v.copy(), self.p.copy(), self.a.copy()
        return other

    @property
    def xcom(self) -> np.ndarray:
        return self.x + self.v / self.cfg.omega0

    def update(self, force: np.ndarray, target: np.ndarray, hull: np.ndarray, react: bool, dt: float,
               jump: bool = False, felt_force: np.ndarray | None = None) -> None:
        cfg, w = self.cfg, self.cfg.omega0
        command = self.xcom + cfg.capture_gain * (self.xcom - target) if react else target
        if react and felt_force is not None:
            # Leaning into a sustained push: the CoP leads by F / (m omega0^2) so that the XCoM stays put.
            command = command + felt_force / (cfg.mass_kg * w * w)
        # At touchdown the CoP moves under the landing foot at once (weight acceptance); within a
        # support phase it follows its command with the ankle's lag.
        rate = 1.0 if jump else dt / cfg.cop_lag_s
        self.p = project(self.p + (command - self.p) * rate, hull)
        self.a = w * w * (self.x - self.p) + force / cfg.mass_kg
        self.v = self.v + self.a * dt
        self.x = self.x + self.v * dt


def simulate_push(direction_deg: float, force_N: float, duration_s: float, onset_s: float,
                  cfg: BalanceConfig, feet_rest: np.ndarray, preferred_foot: int = 1,
                  wall_x: float | None = None) -> BalanceTrajectory:
    """Simulate the pushed pendulum and plan its steps; the body faces +x in quiet stance."""
    per_frame = int(round(cfg.sample_hz / cfg.fps))
    dt = 1.0 / cfg.sample_hz
    d = np.array([math.cos(math.radians(direction_deg)), math.sin(math.radians(direction_deg))])
    feet = np.array(feet_rest, dtype=float)
    rest_target = feet.mean(axis=0) + np.array(cfg.com_rest_offset)
    body = _Pendulum(cfg, rest_target)
    target = rest_target.copy()
    contact: tuple[int, ...] = (0, 1)
    ctrl_contact: tuple[int, ...] = (0, 1)
    phase, steps = "stand", []
    pending: Step | None = None
    n_recovery, t_phase = 0, 0.0
    max_samples = int((onset_s + 8.0) * cfg.sample_hz)
    end_sample = int(round((onset_s + cfg.no_step_hold_s) * cfg.sample_hz))
    log: dict[str, list] = {k: [] for k in ("com", "vel", "acc", "cop", "force")}
    captured = False

    def frame_ceil(time: float) -> int:
        return int(math.ceil(time * cfg.fps - 1e-9)) * per_frame

    def force_at(time: float) -> np.ndarray:
        return force_N * float(push_profile(time, onset_s, duration_s)) * d

    def felt_at(time: float) -> np.ndarray:
        return force_at(time - cfg.reaction_delay_s)

    def hull_of(ids: tuple[int, ...]) -> np.ndarray:
        return support_hull(feet, ids, cfg.cop_margin_m, cfg.toe_margin_m)

    def start_step(foot: int, i: int, kind: str, swing: float) -> Step:
        t_lift = frame_ceil(i * dt) * dt
        return Step(foot=foot, t_lift=t_lift, t_land=t_lift + round(swing * cfg.fps) / cfg.fps,
                    start=feet[foot].copy(), end=feet[foot].copy(), kind=kind)

    def ongoing_push_shift(t_land: float) -> np.ndarray:
        # A push still acting at touchdown keeps driving the XCoM: with the CoP fixed at p, the XCoM obeys
        # xi' = omega0 (xi - p) + F / (m omega0). Capturing it by the push's end needs the foot a further
        # F / (m omega0^2) (1 - exp(-omega0 tau)) along the push (tau: the push time left after touchdown).
        tau = max(onset_s + duration_s - t_land, 0.0)
        w = cfg.omega0
        return force_at(t_land) / (cfg.mass_kg * w * w) * (1.0 - math.exp(-w * tau))

    def trailing_out_of_reach() -> bool:
        # While a push goes on, the body travels away from the foot that stepped last but one; once that
        # foot is out of its hip's reach it steps too (walking with the push) instead of dragging behind.
        trailing = 1 - steps[-1].foot
        side = 1.0 if trailing == 0 else -1.0
        hip = body.x + np.array([0.0, side * cfg.hip_half_width_m])
        return float(np.linalg.norm(feet[trailing] - hip)) > cfg.follow_reach_m

    def place_recovery(step: Step, i: int) -> np.ndarray:
        # Look ahead through the single-support phase to the XCoM at touchdown.
        ghost = body.copy()
        stance = 1 - step.foot
        ghost_hull = hull_of((stance,))
        for j in range(i, int(round(step.t_land * cfg.sample_hz))):
            ghost.update(force_at(j * dt), target, ghost_hull, True, dt, felt_force=felt_at(j * dt))
        xi = ghost.xcom
        step.xcom_at_land = xi.copy()
        xi = xi + ongoing_push_shift(step.t_land)
        n = np.array([-d[1], d[0]])
        along = xi @ d + cfg.xcom_offset_m
        # Across the push the foot keeps its lane unless the XCoM drifted out of it in single support.
        lane, drift = step.start @ n, xi @ n
        across = drift + math.copysign(min(abs(drift - lane), cfg.xcom_offset_lateral_m), drift - lane)
        goal = along * d + across * n
        side = 1.0 if step.foot == 0 else -1.0  # left foot stays left of the right foot
        gap = side * (goal[1] - feet[stance, 1])
        crossed_gap = -(2 * FOOT_HALF_WIDTH + cfg.crossover_clearance_m)
        if cfg.crossover and side * d[1] < -0.5 and gap < crossed_gap:
            # The trailing foot crosses the stance foot, fully past it, so that the soles need only a short
            # fore-aft offset (the swing leg passes in front of, or behind, the stance leg).
            goal[1] = feet[stance, 1] + side * max(gap, -cfg.max_crossover_m)
            if d[0] < -0.2:
                goal[0] = min(goal[0], feet[stance, 0] - cfg.crossover_ahead_m)
            else:
                goal[0] = max(goal[0], feet[stance, 0] + cfg.crossover_ahead_m)
        elif gap < cfg.min_width_m or gap > cfg.max_width_m:
            goal[1] = feet[stance, 1] + side * float(np.clip(gap, cfg.min_width_m, cfg.max_width_m))
            if abs(d[0]) > 0.2:
                goal[0] = (along - d[1] * goal[1]) / d[0]
        if wall_x is not None:
            goal[0] = min(goal[0], wall_x - FOOT_HALF_LENGTH - 0.05)
        # Leg reach: the sole must land within reach of its hip (CoM at touchdown + hip offset).
        hip = ghost.x + np.array([0.0, side * cfg.hip_half_width_m])
        gap_hip = goal - hip
        if np.linalg.norm(gap_hip) > cfg.max_reach_m:
            goal = hip + gap_hip * (cfg.max_reach_m / np.linalg.norm(gap_hip))
        delta = goal - step.start
        length = float(np.linalg.norm(delta))
        backward = max(-delta[0], 0.0) / max(length, 1e-9)
        limit = cfg.max_step_m + (cfg.max_backward_step_m - cfg.max_step_m) * backward
        if length > limit:
            goal = step.start + delta * (limit / length)
        return goal

    for i in range(max_samples):
        t = i * dt
        landed = False
        if pending is not None and phase.startswith("pre") and i >= int(round(pending.t_lift * cfg.sample_hz)):
            if pending.kind == "recovery":
                pending.end = place_recovery(pending, i)
            contact = (1 - pending.foot,)
            ctrl_contact = contact
            phase = "swing"
        if phase == "swing" and i >= int(round(pending.t_land * cfg.sample_hz)):
            feet[pending.foot] = pending.end
            landed = True
            if pending.kind == "closing":
                pending.xcom_at_land = body.xcom.copy()
            steps.append(pending)
            contact = ctrl_contact = (0, 1)
            if pending.kind == "recovery":
                n_recovery += 1
                lead = pending.foot
                target = feet[lead] + np.array(cfg.com_foot_offset)
                phase, t_phase = "settle", t
            else:
                target = feet.mean(axis=0) + np.array(cfg.com_rest_offset)
                phase = "final"
                end_sample = int(round(pending.t_land * cfg.sample_hz + cfg.final_hold_s * cfg.sample_hz))
            pending = None
        if phase in ("stand", "settle") and t >= onset_s and n_recovery < cfg.max_recovery_steps \
                and (signed_distance(body.xcom, hull_of(contact)) > cfg.step_trigger_margin_m
                     or (phase == "settle" and t < onset_s + duration_s and trailing_out_of_reach())):
            lateral = d[1]
            if n_recovery > 0:
                foot = 1 - steps[-1].foot
            elif abs(lateral) > 0.3:
                foot = 0 if lateral > 0 else 1
            else:
                foot = preferred_foot
            lift_time = max(t + cfg.preswing_s, onset_s + cfg.step_onset_min_s)
            swing = cfg.swing_s + (cfg.lateral_swing_s - cfg.swing_s) * abs(lateral)
            pending = start_step(foot, int(math.ceil(lift_time * cfg.sample_hz - 1e-9)), "recovery", swing)
            phase = "pre_recovery"
        if phase == "settle":
            waited = t - t_phase
            settled = np.linalg.norm(body.xcom - target) < cfg.settle_xcom_m
            pushed = t < onset_s + duration_s
            if waited >= cfg.settle_min_s and not pushed and (settled or waited >= cfg.settle_max_s):
                lead = steps[-1].foot
                pending = start_step(1 - lead, i + int(round(cfg.preswing_s * cfg.sample_hz)), "closing",
                                     cfg.closing_swing_s)
                side = 1.0 if pending.foot == 0 else -1.0
                pending.end = feet[lead] + np.array([0.0, side * cfg.stance_width_m])
                ctrl_contact = (lead,)
                phase = "pre_closing"
        if phase == "pre_recovery" and t >= pending.t_lift - cfg.preswing_s - 1e-9:
            # Weight shifts onto the stance foot only just before lift-off: shifting early would
            # speed the CoM away (the CoP leaves the side it is falling toward).
            ctrl_contact = (1 - pending.foot,)
        react = t >= onset_s + cfg.reaction_delay_s
        log["com"].append(body.x.copy())
        log["vel"].append(body.v.copy())
        log["cop"].append(body.p.copy())
        log["force"].append(force_at(t))
        if phase in ("stand", "final") and i >= end_sample and i % per_frame == 0:
            log["acc"].append(body.a.copy())
            captured = bool(np.linalg.norm(body.v) < CAPTURED_SPEED)
            break
        body.update(force_at(t), target, hull_of(ctrl_contact), react, dt, jump=landed, felt_force=felt_at(t))
        log["acc"].append(body.a.copy())
    n = len(log["com"])
    return BalanceTrajectory(t=np.arange(n) * dt, com=np.array(log["com"]), com_vel=np.array(log["vel"]),
                             com_acc=np.array(log["acc"]), cop=np.array(log["cop"]),
                             force=np.array(log["force"]), steps=steps, feet_rest=np.array(feet_rest),
                             captured=captured)
