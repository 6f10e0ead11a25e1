"""Pretraining rewards (paper Eqs. 1-3), pure functions vectorised over a leading agent axis N.

Sign of the angular-momentum term of Eq. 3. With the CoP ``c`` on the floor, the ground force ``f`` and
the CoM ``x``, the rate of angular momentum about the CoM is ``dL/dt = (c - x) x f``. Its y and x
components give

    c_x = x_x - (x_z f_x + dL_y/dt) / f_z,        c_y = x_y - (x_z f_y - dL_x/dt) / f_z.

Momentum regulation asks for ``f_{x,y} = dp/dt = -d_l p`` and ``dL/dt = -d_h L``, hence

    CoP_target,x = CoM_x + d_l p_x CoM_z / f_z + d_h L_y / f_z          (the paper's Eq. 3)
    CoP_target,y = CoM_y + d_l p_y CoM_z / f_z - d_h L_x / f_z          (the y analogue: minus sign on L_x).

A forward push (p_x > 0) thus moves the CoP target forward of the CoM: ankle pressure first, a step when
the target leaves the foot.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pushstep.physics.measures import GRAVITY, distance_outside_hull, extrapolated_com, wrap_angle
from pushstep.physics.measures import support_centre  # noqa: F401 (re-exported)

WEIGHTS = (0.6, 0.2, 0.2)
"""Eq. 1: w_i (imitation), w_g (balance), w_q (quality)."""
QUALITY_TERMS = ("foot", "heading", "effort")
"""The terms of r_quality (the columns of :func:`quality_terms`), in order."""


@dataclass(frozen=True)
class RewardConfig:
    """Constants of the balance and quality rewards."""

    d_l: float = 4.0
    """Linear-momentum damping of Eq. 3, 1/s."""
    d_h: float = 6.0
    """Angular-momentum damping of Eq. 3, 1/s."""
    min_support_fraction: float = 0.3
    """f_z in Eq. 3 is clamped below to this fraction of body weight (f_z -> 0 in push-off would blow up)."""
    foot_slide_scale_m: float = 0.01
    """r_foot = exp(-sliding / scale), sliding = metres the supporting feet moved in one control step."""
    heading_scale_rad: float = 0.35
    """Scale of r_heading's narrow term exp(-|heading - initial heading| / scale)."""
    heading_wide_share: float = 0.0
    """Share of r_heading given to the wide term (1 + cos(heading - initial heading)) / 2, whose gradient
    reaches every deviation; the narrow term alone is flat beyond ~60 deg (exp(-3) at scale 0.35), where
    policies that turn 45-140 deg away from a push get no signal back."""
    effort_scale_J: float = 20.0
    """r_effort = exp(-(KE - KE_com) / scale): kinetic energy beyond the whole-body translation."""
    heading_progress_weight: float = 0.0
    """k of the potential-based shaping of r_heading (Ng, Harada and Russell 1999) with potential k r_heading:
    r_heading + k (discount r_heading(now) - r_heading(before)). It leaves the best policy as it is and pays a
    turn back when it happens: at discount 0.97 (30 Hz) a turn that pays off after 1.4 s is otherwise worth a
    quarter of its gain. 0 = off."""
    discount: float = 0.97
    """The discount of the shaping; it must be the learner's (``ppo.gamma``) for the shaping to be potential-based."""
    capture_weight: float = 0.0
    """Per metre: r_balance loses this times the distance (capped at ``capture_cap_m``) by which the capture
    point (Hof's XCoM) lies outside the convex hull of both soles while both feet are on the ground
    (:func:`capture_penalty`). Why: after a push from in front or behind the 3 h policies lift a foot 0.27-0.68 s
    after the capture point has left their support, when it is 33-88 cm outside it, and fall; the shipped
    policy lifts one 0.13-0.20 s after, 8-15 cm out (session 31, seed 41, 60-195 N). Eq. 2 does not see that the
    stance can no longer hold; the penalty does, and stops once a foot leaves the ground. 0 = off."""
    capture_cap_m: float = 1.0
    """Distance at which :func:`capture_penalty` stops growing, metres."""
    imitation_gate_cap: float = 1.0
    """The most r_imit (in [-1, 1]) a control step may earn while both feet are down and the capture point is
    more than ``imitation_gate_margin_m`` outside them (:func:`gate_imitation`, applied by the learner). Why: the
    3 h policies' own discriminator scores such a stance +0.38 after a push straight in front and their backward
    step -0.99, so the imitation term, 0.6 of Eq. 1, pays 0.41 a step for the wait that ends in the fall
    (session 33, ``diag/disc_stance.py``); the clips' first 0.3 s after a push are such a stance, and the
    discriminator cannot tell the one that still holds from the one that no longer can. Session 34, cap -1 from
    the warm-up checkpoint: 0.836 on fresh seeds at 3 h against 0.895 without it; the first step straight in
    front came no sooner. 1 = off."""
    imitation_gate_margin_m: float = 0.05
    """Capture-point distance outside the stance beyond which :attr:`imitation_gate_cap` applies, metres."""
    quality_shares: tuple[float, float, float] = (1 / 3, 1 / 3, 1 / 3)
    """Shares of r_foot, r_heading and r_effort in r_quality (non-negative, summing to 1): r_quality is their
    weighted mean, so w_q of Eq. 1 is what it was. Equal shares = the plain mean."""

    @property
    def needs_stance_gap(self) -> bool:
        """The capture penalty or the imitation gate is on, so the env measures :func:`stance_capture_gap`."""
        return self.capture_weight > 0 or self.imitation_gate_cap < 1.0

    def __post_init__(self) -> None:
        shares = np.asarray(self.quality_shares, dtype=float)
        if not (self.capture_weight >= 0 and self.capture_cap_m > 0):
            raise ValueError(f"capture_weight must be >= 0 and capture_cap_m > 0, got {self.capture_weight!r} "
                             f"and {self.capture_cap_m!r}")
        if not (-1.0 <= self.imitation_gate_cap <= 1.0 and self.imitation_gate_margin_m >= 0):
            raise ValueError(f"imitation_gate_cap must lie in [-1, 1] and imitation_gate_margin_m be >= 0, got "
                             f"{self.imitation_gate_cap!r} and {self.imitation_gate_margin_m!r}")
        if shares.shape != (len(QUALITY_TERMS),) or not np.all(np.isfinite(shares)) or np.any(shares < 0) \
                or abs(shares.sum() - 1.0) > 1e-6:
            raise ValueError(f"quality_shares: need {len(QUALITY_TERMS)} non-negative shares summing to 1, "
                             f"got {self.quality_shares!r}")


def com_target(bos_centre: np.ndarray, rest_height: float) -> np.ndarray:
    """(N, 3) CoM target of Eq. 2: the base-of-support centre at the resting CoM height."""
    return np.concatenate([bos_centre, np.full((len(bos_centre), 1), rest_height)], axis=1)


def cop_target(com: np.ndarray, momentum: np.ndarray, angular_momentum: np.ndarray, vertical_force: np.ndarray,
               mass: np.ndarray | float, cfg: RewardConfig = RewardConfig()) -> np.ndarray:
    """(N, 2) CoP target of Eq. 3 (module docstring), from CoM (N, 3), linear momentum p (N, 3), angular
    momentum about the CoM L (N, 3) and the vertical ground force f_z (N,)."""
    fz = np.maximum(vertical_force, cfg.min_support_fraction * np.asarray(mass) * GRAVITY)
    x = com[:, 0] + cfg.d_l * momentum[:, 0] * com[:, 2] / fz + cfg.d_h * angular_momentum[:, 1] / fz
    y = com[:, 1] + cfg.d_l * momentum[:, 1] * com[:, 2] / fz - cfg.d_h * angular_momentum[:, 0] / fz
    return np.stack([x, y], axis=1)


def r_balance(com: np.ndarray, com_goal: np.ndarray, cop: np.ndarray, cop_goal: np.ndarray,
              cop_valid: np.ndarray) -> np.ndarray:
    """Eq. 2: exp(-||CoM - CoM_target||) + exp(-||CoP - CoP_target||), in [0, 2]; distances in metres,
    the CoP term horizontal. Without foot contact there is no CoP and its term is 0."""
    com_term = np.exp(-np.linalg.norm(com - com_goal, axis=1))
    cop_term = np.exp(-np.linalg.norm(cop[:, :2] - cop_goal, axis=1))
    return com_term + np.where(cop_valid, cop_term, 0.0)


def stance_capture_gap(com: np.ndarray, com_velocity: np.ndarray, sole_corners: np.ndarray,
                       foot_contact: np.ndarray) -> np.ndarray:
    """(N,) metres by which the XCoM = CoM + v / sqrt(g / 0.93 m) (CoM (N, 3), its velocity (N, 3)) lies outside
    the convex hull of the sole corners (N, 2 feet, 4, >= 2) while both feet (N, 2) touch the ground; 0 inside
    the hull and 0 with a foot up. A stance whose capture point is outside its support cannot stop the body
    without a step (linear inverted pendulum)."""
    xcom = extrapolated_com(com, com_velocity)
    corners = np.asarray(sole_corners)[..., :2].reshape(len(xcom), -1, 2)
    both_down = np.asarray(foot_contact, bool).all(axis=1)
    outside = distance_outside_hull(xcom, corners, np.ones(corners.shape[:2], bool))
    return np.where(both_down, outside, 0.0)


def capture_penalty(stance_gap_m: np.ndarray, cfg: RewardConfig = RewardConfig()) -> np.ndarray:
    """(N,) ``capture_weight`` min(d, ``capture_cap_m``), d the :func:`stance_capture_gap` (0 with a foot up)."""
    return cfg.capture_weight * np.minimum(np.asarray(stance_gap_m), cfg.capture_cap_m)


def gate_imitation(r_imit: np.ndarray, stance_gap_m: np.ndarray, margin_m: float, cap: float) -> np.ndarray:
    """r_imit (in [-1, 1]) capped at ``cap`` where the :func:`stance_capture_gap` exceeds ``margin_m``: a
    stance the capture point has left earns no more imitation reward than ``cap``, however much it looks like
    the clips' (their first 0.3 s after a push are such a stance). Elsewhere r_imit is unchanged."""
    r_imit = np.asarray(r_imit)
    return np.where(np.asarray(stance_gap_m) > margin_m, np.minimum(r_imit, cap), r_imit)


def internal_kinetic_energy(kinetic_energy: np.ndarray, mass: np.ndarray | float, com_velocity: np.ndarray) -> np.ndarray:
    """(N,) kinetic energy minus that of the whole-body translation 1/2 m |v_com|^2 (Koenig's theorem):
    the energy of limbs moving relative to the CoM, which a push does not require."""
    return np.maximum(kinetic_energy - 0.5 * np.asarray(mass) * np.sum(com_velocity ** 2, axis=1), 0.0)


def r_heading(turn: np.ndarray, cfg: RewardConfig = RewardConfig()) -> np.ndarray:
    """(1 - w) exp(-|d| / s_h) + w (1 + cos d) / 2 in [0, 1] for the turn d (radians) from the start heading,
    w = ``heading_wide_share``."""
    turn = wrap_angle(turn)
    w = cfg.heading_wide_share
    return (1.0 - w) * np.exp(-np.abs(turn) / cfg.heading_scale_rad) + w * 0.5 * (1.0 + np.cos(turn))


def quality_terms(sliding_m: np.ndarray, heading: np.ndarray, heading0: np.ndarray, internal_energy: np.ndarray,
                  cfg: RewardConfig = RewardConfig(), previous_heading: np.ndarray | None = None) -> np.ndarray:
    """(N, 3) the terms of r_quality, ``QUALITY_TERMS``: r_foot = exp(-sliding / s_f), :func:`r_heading` of the
    turn d = wrap(heading - heading0), r_effort = exp(-KE_internal / s_e), each in [0, 1].

    With ``heading_progress_weight`` k > 0 and the ``previous_heading`` of the step's start, r_heading gains the
    shaping k (discount r_heading(d) - r_heading(d_before)) (then it may leave [0, 1])."""
    r_foot = np.exp(-sliding_m / cfg.foot_slide_scale_m)
    heading_term = r_heading(heading - heading0, cfg)
    if cfg.heading_progress_weight > 0 and previous_heading is not None:
        before = r_heading(previous_heading - heading0, cfg)
        heading_term = heading_term + cfg.heading_progress_weight * (cfg.discount * heading_term - before)
    r_effort = np.exp(-internal_energy / cfg.effort_scale_J)
    return np.stack([r_foot, heading_term, r_effort], axis=1)


def r_quality(sliding_m: np.ndarray, heading: np.ndarray, heading0: np.ndarray, internal_energy: np.ndarray,
              cfg: RewardConfig = RewardConfig(), previous_heading: np.ndarray | None = None) -> np.ndarray:
    """r_quality = the ``quality_shares``-weighted mean of :func:`quality_terms` (equal shares by default:
    (r_foot + r_heading + r_effort) / 3)."""
    return quality_of_terms(quality_terms(sliding_m, heading, heading0, internal_energy, cfg, previous_heading), cfg)


def quality_of_terms(terms: np.ndarray, cfg: RewardConfig = RewardConfig()) -> np.ndarray:
    """(N,) r_quality from its (N, 3) :func:`quality_terms`: their ``quality_shares``-weighted mean."""
    return terms @ np.asarray(cfg.quality_shares, dtype=terms.dtype)


def first_step_leg(air_steps: np.ndarray, min_air_steps: int, awaiting: np.ndarray) -> np.ndarray:
    """(N,) the leg of an agent ``awaiting`` its first step that has kept one foot alone off the ground for
    ``min_air_steps`` control steps this step: +1 left, -1 right; 0 where no foot got there, where both did at
    once (a hop), and where the agent is not awaiting.

    ``air_steps``: (N, 2) control steps each foot (left, right) has been off the ground without a break, this
    step included. A foot reaches the count once per flight (the step on which it equals ``min_air_steps``), so
    brief lift-offs (the feet chatter under the exploration noise) do not count as steps."""
    stepped = np.asarray(air_steps) == min_air_steps
    leg = np.where(stepped[:, 0] & ~stepped[:, 1], 1.0, 0.0) - np.where(stepped[:, 1] & ~stepped[:, 0], 1.0, 0.0)
    return np.where(np.asarray(awaiting, bool), leg, 0.0)


def first_step_events(air_steps: np.ndarray, min_air_steps: int, lead_leg: np.ndarray,
                      awaiting: np.ndarray) -> np.ndarray:
    """(N,) +1 where an agent ``awaiting`` its first step has kept only its preferred foot off the ground for
    ``min_air_steps`` control steps, -1 where the other foot or both got there first, 0 elsewhere
    (:func:`first_step_leg` for the arguments; ``lead_leg`` (N,): +1 left, -1 right)."""
    stepped = (np.asarray(air_steps) == min_air_steps).any(axis=1) & np.asarray(awaiting, bool)
    leg = first_step_leg(air_steps, min_air_steps, awaiting)
    return np.where(stepped, np.where(leg == np.sign(lead_leg), 1.0, -1.0), 0.0)


def imitation_column(r_imit: np.ndarray) -> np.ndarray:
    """The imitation term of Eq. 1 before weighting: (r_imit + 1) / 2 in [0, 1]."""
    return 0.5 * (np.asarray(r_imit) + 1.0)


def total_reward(r_imit: np.ndarray, balance: np.ndarray, quality: np.ndarray,
                 weights: tuple[float, float, float] = WEIGHTS) -> np.ndarray:
    """Eq. 1: w_i (r_imit + 1) / 2 + w_g r_balance + w_q r_quality."""
    w_i, w_g, w_q = weights
    return w_i * imitation_column(r_imit) + w_g * balance + w_q * quality
