"""The push-recovery environment's configuration: every episode, curriculum and start setting, one field each.

Kept apart from :mod:`pushstep.learn.envs` so the settings can be read (and validated) without the simulation;
``EnvConfig`` is re-exported there.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from pushstep.learn import rewards as R


@dataclass(frozen=True)
class EnvConfig:
    """Episodes of the push-recovery environment."""

    n_envs: int = 64
    """Number of agents (parallel episodes)."""
    n_scenes: int = 2
    """Scenes the agents are split into, each stepped by its own thread (use the number of cores)."""
    spacing_m: float = 6.0
    """Distance between neighbouring agents of the grid (isolated: they never touch)."""
    wall_probability: float = 0.5
    """Chance that a neutral-stance episode has the wall 1 m ahead (the dataset's wall, prompting arm raising);
    reference starts take their clip's wall. The wall is not observed, and the evaluation runs without it."""
    wall_distance_m: float = 1.0
    """Distance from the pelvis to the wall's near face."""
    push_angle_deg: tuple[float, float] = (0.0, 360.0)
    """Push direction relative to the heading, uniform in this range (0 = pushed forward)."""
    angle_focus_share: float = 0.0
    """Share of the sampled pushes whose direction is drawn from ``angle_focus_sectors`` equal sectors of
    ``push_angle_deg`` in proportion to each sector's running fall rate plus ``angle_focus_floor``
    (:mod:`~pushstep.learn.angle_focus`); the rest stay uniform. 0 = uniform only. Gives the directions the
    policy falls in (pushes from behind) more practice without leaving any out."""
    angle_focus_sectors: int = 16
    """Sectors of the focused draw (16 = the Table-1 directions' 22.5 deg)."""
    angle_focus_memory: float = 0.02
    """Step of a sector's running fall rate per finished pushed episode in it (about 1/memory episodes)."""
    angle_focus_floor: float = 0.05
    """Added to every sector's fall rate before normalising: a sector the policy never falls in still gets
    floor / (sum of rates + sectors * floor) of the focused draws."""
    angle_focus_from_N: float = 0.0
    """The focus applies only while the curriculum's F_max is at least this (0 = from the start). The focus from
    sample 0 held F_max at 70-90 N for 16.6M samples (uniform directions: 140 N by 16.0M; session 27), so a recipe
    may switch it on once the policy steps."""
    push_force_N: tuple[float, float] = (70.0, 200.0)
    """Push magnitude range once the curriculum is complete."""
    push_duration_s: tuple[float, float] = (0.7, 1.3)
    """Push duration, uniform."""
    push_onset_s: tuple[float, float] = (0.3, 1.5)
    """Push start after the episode start, uniform."""
    no_push_probability: float = 0.1
    """Chance of an episode without a push (standing still must stay a good answer)."""
    episode_s: float = 4.5
    """Episode length; reaching it is a time-out (bootstrapped), not a terminal state."""
    joint_noise_rad: float = 0.02
    """Standard deviation of the noise added to the initial joint angles."""
    reference_start_probability: float = 0.0
    """Chance that a sampled episode starts from a random frame of a random reference clip (pose and
    velocity, wall as in the clip) instead of the neutral stance; needs ``reference`` states. Such episodes
    still get a sampled push but do not count for the curriculum."""
    reference_turn_share: float = 0.0
    """Share of the reference starts drawn from turning clips' frames (:attr:`ReferenceStates.turning`); 0 draws
    every frame alike, so turning clips get their share of the frames."""
    reference_pushed_share: float = 0.0
    """Share of the reference starts drawn from frames under a clip's push (:attr:`ReferenceStates.pushed`; the
    trainer then keeps those frames): the episode goes on with that push, its force and world direction, for
    the rest of the clip's push, from the first step. Why: within the 3 h budget the policies wait 0.4-0.6 s
    after a push straight in front or behind before the first step and fall, and never reach the states of a
    recovery under a sustained push that the clips show; a start there shows them. 0 = off (those frames are
    not start states)."""
    heading_offset_probability: float = 0.0
    """Chance that an episode from the neutral stance (not a reference start) begins with its start heading,
    the reference of r_heading (observed with ``observe_heading``), moved by an angle uniform in
    +-``heading_offset_deg``: the agent starts turned away from it and is rewarded for turning back, the
    second half of a recovery in which a push has turned it. Only sampled episodes; evaluation never moves it."""
    heading_offset_deg: float = 90.0
    """Largest start-heading offset (degrees) of ``heading_offset_probability``."""
    curriculum_start_N: float = 40.0
    """Initial maximum push force. While the curriculum runs, forces are uniform in [lo, F_max] with lo
    rising from 0 to push_force_N[0] with the curriculum's progress (DESIGN 6b: including 0 N is essential).
    Equal to ``curriculum_final_N`` (a run started from one that got there), the curriculum has ended: lo is
    push_force_N[0] from the start."""
    curriculum_final_N: float = 250.0
    """Last maximum force of the curriculum (beyond push_force_N[1], to generalise up to 240 N)."""
    curriculum_step_N: float = 10.0
    """Change of F_max per curriculum decision."""
    curriculum_threshold: float = 0.75
    """Survival rate of the last ``curriculum_episodes`` pushed episodes that raises F_max by one step."""
    curriculum_lower: float = 0.4
    """Survival rate below which F_max goes back one step (not below curriculum_start_N)."""
    curriculum_episodes: int = 100
    """Pushed episodes a curriculum decision needs (fewer made F_max ratchet up on noise)."""
    sector_curriculum: bool = False
    """Each of the ``angle_focus_sectors`` equal push-direction sectors keeps its own force ceiling, stepped by
    the curriculum's threshold, lower bound and step from that sector's own pushed episodes (the ones the
    curriculum counts); a neutral-stance or reference start's sampled force is drawn up to the smaller of its
    sector's ceiling and F_max (:mod:`pushstep.learn.sector_curriculum`; pushes continued from a clip keep the
    clip's force). Why: F_max climbs on the sides' survival, and the sagittal pushes are then mostly beyond
    recovery. Off, nothing is drawn or counted differently."""
    sector_curriculum_episodes: int = 20
    """Episodes of one sector a decision of its ceiling needs (16 sectors see ~6 of the 100 episodes F_max's
    decision needs)."""
    action_scale: float = 1.0
    """Targets are neutral pose + action * scale * half joint range (clipped to the range): action 0 holds
    the neutral stance."""
    action_smoothing: float = 0.0
    """PD target = smoothing * previous target + (1 - smoothing) * the action's target (a first-order
    low-pass; the previous target starts at the episode's start pose). 0 applies actions as they are. The
    exploration noise of a Gaussian policy is white: at 30 Hz on this stiff body it makes the feet chatter
    (about 10 lift-offs per second at std 0.08) and fells the noisy policy at pushes its mean survives."""
    observe_heading: bool = False
    """Append :func:`~pushstep.learn.observations.heading_features` (the start heading in the current heading
    frame) to the observation. Without it r_heading is unobservable: the link features do not change when the
    whole body turns, so a policy turned by a push cannot know it should turn back."""
    observe_lead_leg: bool = False
    """Give every agent a preferred stepping leg, left or right with equal chance per episode, and append it to
    the observation (+1 left, -1 right; :data:`~pushstep.learn.observations.LEAD_LEG_FEATURES`). Why: a
    mirror-symmetric policy's mean action is symmetric in a symmetric state, so pushed straight from the front
    it cannot choose a leg to step with, and only the exploration noise makes it step in training (session 28:
    noise in the first 0.5 s after the onset alone raised the mean policy's Table-1 success at 180 deg from
    0.22 to 0.69). With the leg observed, the mirror maps a left-footed agent to a right-footed one, and the
    mean can break the tie."""
    disc_heading: bool = False
    """Give every frame of the discriminator windows the turn from the episode's reference heading (cos, sin;
    :func:`~pushstep.learn.features.pose_windows`); the reference clips' windows get theirs from each clip's
    heading reference (first frame, or a turning clip's target). The link features are heading-invariant,
    so without this the imitation term (weight 0.6) cannot tell an agent that a push left turned from one
    that kept its heading: only r_heading (0.2 / 3) can."""
    disc_lead_leg: bool = False
    """Give every frame of the discriminator windows the episode's preferred leg (+1 left, -1 right; needs
    ``observe_lead_leg``); the reference windows carry the leg their clip steps with first where the push leaves
    that a free choice (:func:`~pushstep.learn.reference_states.clip_lead_legs`), and both values elsewhere.
    Why: the preferred leg alone stayed unused (session 28: its input weights grew to a norm of 0.05 in 13M
    samples, the mean action still chose no leg straight in front); as a condition of the imitation reward,
    stepping with the other leg first is rewarded less, so the choice carries a reward PPO can follow."""
    lead_step_reward: float = 0.0
    """Added to r_foot (so r_quality gains it times r_foot's ``quality_shares`` entry) on the control step an agent
    pushed within ``lead_step_sector_deg`` of straight in front or behind (relative to its facing at the push's
    onset) first keeps a foot off the ground for ``lead_step_air_s`` after the onset: +this when that is only its
    preferred leg's foot, -this when it is the other or both (:func:`~pushstep.learn.rewards.first_step_events`;
    needs ``observe_lead_leg``). Why: pushed straight on, a mirror-symmetric policy's mean action steps with
    neither leg (session 29: straight behind it lifts both feet at once in 6 of 12 trials, straight in front it
    stands 0.7-0.9 s before it shuffles);
    in training the exploration noise picks a leg, so nothing rewards the mean for choosing one, and the
    observed leg alone stayed unused. 0 = off."""
    lead_step_air_s: float = 0.1
    """How long a foot must stay off the ground to count as a step for ``lead_step_reward`` and
    ``lead_leg_hindsight`` (rounded to control steps, at least one). Session 29: counting every lift-off, the
    exploration noise's chatter decided the event (sampled actions lifted a foot 0.17 s after the onset at every
    force, with either leg as often)."""
    lead_step_sector_deg: float = 15.0
    """Half-width of the sectors around straight in front and straight behind where ``lead_step_reward`` and
    ``lead_leg_hindsight`` apply; pushed further off the sagittal line, the push itself decides which leg steps."""
    quiet_onset_scale: float = 1.0
    """Multiplier of the exploration std (the collector's noise, and the log-probabilities PPO takes of it) for
    a neutral start's agent pushed within ``lead_step_sector_deg`` of straight in front or behind, from
    ``quiet_onset_lead_s`` before the push's onset until its first step (one foot off the ground for
    ``lead_step_air_s``) (:meth:`PushRecoveryEnv.exploration_scale`). Why: at the onset of such a push the state
    is nearly left-right symmetric and a mirror-symmetric mean action cannot choose a leg; in training the noise
    chooses one within a control step or two, so the evaluation's mean actions, with only the start's joint noise
    to break the tie, wait 0.4-0.6 s and fall (sessions 28-34: 0.00-0.20 straight on, 1.00 at 10-22.5 deg off
    it), while training hardly sees that wait. With less noise there, the episodes that survive are those whose
    mean amplifies a small asymmetry in time. Session 35, 0.3 from the warm-up checkpoint: 0.846 on fresh seeds at
    3 h against 0.889 without it, and the failing band around the sagittal line widened from 6 to 10 deg. 1 = off."""
    quiet_onset_lead_s: float = 0.3
    """How long before the onset ``quiet_onset_scale`` starts (before the onset the noise of the stance would
    otherwise have made the state asymmetric already)."""
    quiet_onset_from_N: float = 0.0
    """The quiet onset acts only once the curriculum's push limit F_max has reached this (as
    ``angle_focus_from_N``). Why: session 40's run with the antisymmetric quiet onset from sample 0 kept F_max at
    60-70 N from 4M to 19M samples (seed 0 without it: 120 N by 12M, 250 N by 25M; seed 1 without it stalled too,
    at 70-90 N to 12M, so the cause is not settled: at 70 N its falls were spread over every direction but those
    behind). The tie-break the quiet onset trains matters only for a policy that already recovers off the sagittal
    line. 0 = from the start."""
    quiet_onset_in_curriculum: bool = True
    """Whether episodes in which the quiet onset acted count towards the curriculum's survival. Off: the curriculum
    judges the policy under its ordinary noise only, so quiet sagittal episodes that fall (the share ``eval
    pretrain``'s mean actions also fall from) cannot hold F_max back; the direction focus still counts them."""
    quiet_onset_antisymmetric: bool = False
    """Apply ``quiet_onset_scale`` to the left-right antisymmetric part of the noise only (the part that moves the
    two sides differently; :mod:`pushstep.learn.exploration_noise`), keeping the full noise on the symmetric part.
    Why: session 35 scaled all of it and lost exploration of the recovery itself; what picks the leg in training is
    the antisymmetric part, so with it quiet, a nearly symmetric state after a sagittal push stays nearly symmetric
    until the mean action breaks the tie (by the preferred leg, the start's asymmetry) or recovers without
    breaking it (both feet at once), which is what the evaluation's mean actions meet. Needs
    ``quiet_onset_scale`` < 1."""
    lead_leg_hindsight: bool = False
    """Hindsight relabelling of the preferred leg (needs ``observe_lead_leg``): pushed within
    ``lead_step_sector_deg`` of straight in front or behind, when the first step after the onset is one foot alone
    off the ground for ``lead_step_air_s`` and that foot is not the preferred leg's, the episode's preferred leg
    becomes that foot's leg from then on, and ``info["lead_leg_relabel"]`` (+1 / -1, 0 elsewhere) asks the
    collector to write it into the observations since the onset (``info["lead_awaiting"]``), as if the agent had
    preferred it all along. Why: the noise picks the leg in training, so the leg observed at the onset said nothing
    about the leg that stepped, and PPO's gains of a step with the left leg and one with the right cancelled at a
    symmetric state (session 29: the first-layer weights of the leg stayed at 0.05, with or without a reward for
    the first step). Relabelled, every one-foot first step is a step with the observed leg. A hop changes nothing."""
    lead_leg_weight_shift_rad: float = 0.0
    """PD-target offset, radians, that puts the weight on the leg that does not step (needs
    ``observe_lead_leg``): with the preferred leg left, left hip abduction and right ankle inversion +this, right
    hip abduction and left ankle inversion -this (mirrored for the right), added to every target of the episode
    (:func:`lead_leg_stance_offset`; 0.05 moves a still stance's CoM 4 cm towards the standing foot, both feet
    flat). Why: a mirror-symmetric policy cannot choose a leg at a mirror-symmetric state, and pushed straight
    on, the 3 h policies' mean actions wait 0.4-0.6 s, where their sampled ones step (sessions 28-33); observed
    alone, the leg went unused. Standing on one leg, the state itself is asymmetric, and the unloaded leg is
    the one free to step, as a person standing at ease steps with the free leg. The controller applies it
    where the policy runs (training, evaluation, scenes). Session 34, 0.05 from the warm-up checkpoint: 0.770 on
    fresh seeds at 3 h against 0.895 without it, and the first step straight on came later. 0 = off."""
    symmetric_start_share: float = 0.0
    """Share of the neutral-stance starts (the reference starts are left as they are; with
    ``reference_start_probability`` 0.5 a share of 0.2 is a tenth of all episodes) that start as ``eval pretrain``'s
    symmetric start does: the neutral stance without joint noise, no wall, no heading offset, pushed exactly
    straight behind or straight in front (0 or 180 deg from the layout heading, either as often) with the
    curriculum's force, onset and duration. Why: the start's joint noise breaks the left-right tie for the policy,
    so training hardly meets the exactly symmetric state in which a mirror-symmetric policy's mean action stays
    symmetric; the 3 h policies of sessions 37-39 fall there straight in front at every force from 100 N
    (``symmetric_start_success`` 0.00-0.44), where the shipped policy steps back on both feet. With
    ``quiet_onset_antisymmetric`` the noise keeps such an episode nearly symmetric until the first step, so the
    recovery it rewards is one the mean action can take. 0 = off (and no draw: the random stream is the same as
    without the field)."""
    heading_limit_deg: float = 0.0
    """End the episode, as a fall does (terminated, not bootstrapped), once the heading has turned more than
    this from the start heading beyond the turn the episode started with (a ``heading_offset_deg`` start or a
    turning clip's frame; it may only turn back from there); 0 = no limit. A hard form of r_heading: a policy
    that turns to take its steps forwards or backwards (easier than stepping sideways) gains survival that
    outweighs r_heading's small per-step loss. The physical fall stays in ``info["fallen"]``; evaluation ignores
    the limit."""
    timestep_s: float = 1.0 / 120.0
    """Physics step."""
    control_hz: float = 30.0
    """Policy rate."""
    rewards: R.RewardConfig = field(default_factory=R.RewardConfig)
    """Constants of the balance and quality rewards."""

    def __post_init__(self) -> None:
        if self.n_envs < 1 or self.n_scenes < 1 or self.n_envs % self.n_scenes:
            raise ValueError("n_envs must be a positive multiple of n_scenes")
        if not 0.0 <= self.action_smoothing < 1.0:
            raise ValueError(f"action_smoothing must be in [0, 1), got {self.action_smoothing!r}")
        for name in ("push_angle_deg", "push_force_N", "push_duration_s", "push_onset_s"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ValueError(f"{name}: need low <= high, got {(lo, hi)}")
        if not 0.0 <= self.wall_probability <= 1.0:
            raise ValueError("wall_probability must be in [0, 1]")
        if not 0.0 <= self.angle_focus_share <= 1.0:
            raise ValueError(f"angle_focus_share must be in [0, 1], got {self.angle_focus_share!r}")
        if self.angle_focus_sectors < 1:
            raise ValueError(f"angle_focus_sectors must be >= 1, got {self.angle_focus_sectors!r}")
        if not 0.0 < self.angle_focus_memory <= 1.0:
            raise ValueError(f"angle_focus_memory must be in (0, 1], got {self.angle_focus_memory!r}")
        if self.angle_focus_floor < 0.0 or (self.angle_focus_floor == 0.0 and self.angle_focus_share > 0):
            raise ValueError(f"angle_focus_floor must be > 0 (>= 0 without focus), got {self.angle_focus_floor!r}")
        if self.angle_focus_from_N < 0.0:
            raise ValueError(f"angle_focus_from_N must be >= 0, got {self.angle_focus_from_N!r}")
        if not 0.0 <= self.reference_start_probability <= 1.0:
            raise ValueError("reference_start_probability must be in [0, 1]")
        if not 0.0 <= self.reference_turn_share <= 1.0:
            raise ValueError("reference_turn_share must be in [0, 1]")
        if not 0.0 <= self.reference_pushed_share <= 1.0:
            raise ValueError("reference_pushed_share must be in [0, 1]")
        if not 0.0 <= self.heading_offset_probability <= 1.0:
            raise ValueError("heading_offset_probability must be in [0, 1]")
        if not 0.0 <= self.heading_offset_deg < 180.0:
            raise ValueError(f"heading_offset_deg must be in [0, 180), got {self.heading_offset_deg!r}")
        if self.disc_lead_leg and not self.observe_lead_leg:
            raise ValueError("disc_lead_leg needs observe_lead_leg (the policy must see the leg it is judged by)")
        if self.lead_leg_hindsight and not self.observe_lead_leg:
            raise ValueError("lead_leg_hindsight needs observe_lead_leg (it relabels the observed leg)")
        if not (0.0 <= self.lead_leg_weight_shift_rad <= 0.2) or (self.lead_leg_weight_shift_rad > 0
                                                                  and not self.observe_lead_leg):
            raise ValueError(f"lead_leg_weight_shift_rad must lie in [0, 0.2] and, when > 0, needs observe_lead_leg; "
                             f"got {self.lead_leg_weight_shift_rad!r}")
        if self.lead_step_reward < 0 or (self.lead_step_reward > 0 and not self.observe_lead_leg):
            raise ValueError("lead_step_reward must be >= 0 and, when > 0, needs observe_lead_leg")
        if not self.lead_step_air_s >= 0.0:
            raise ValueError(f"lead_step_air_s must be >= 0, got {self.lead_step_air_s!r}")
        if not 0.0 <= self.lead_step_sector_deg <= 90.0:
            raise ValueError(f"lead_step_sector_deg must be in [0, 90], got {self.lead_step_sector_deg!r}")
        if not 0.0 < self.quiet_onset_scale <= 1.0:
            raise ValueError(f"quiet_onset_scale must be in (0, 1] (1 = off), got {self.quiet_onset_scale!r}")
        if not self.quiet_onset_lead_s >= 0.0:
            raise ValueError(f"quiet_onset_lead_s must be >= 0, got {self.quiet_onset_lead_s!r}")
        if not self.quiet_onset_from_N >= 0.0:
            raise ValueError(f"quiet_onset_from_N must be >= 0, got {self.quiet_onset_from_N!r}")
        if self.quiet_onset_antisymmetric and self.quiet_onset_scale >= 1.0:
            raise ValueError("quiet_onset_antisymmetric needs quiet_onset_scale < 1 (it says which part of the noise "
                             "that scale applies to)")
        if not 0.0 <= self.symmetric_start_share <= 1.0:
            raise ValueError(f"symmetric_start_share must be in [0, 1], got {self.symmetric_start_share!r}")
        if self.sector_curriculum_episodes < 1:
            raise ValueError(f"sector_curriculum_episodes must be >= 1, got {self.sector_curriculum_episodes!r}")
        if not 0.0 <= self.heading_limit_deg < 180.0:
            raise ValueError(f"heading_limit_deg must be in [0, 180) (0 = off), got {self.heading_limit_deg!r}")
