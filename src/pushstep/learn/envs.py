"""Batched push-recovery training environment: M isolated humanoids in a few scenes, stepped in threads.

Each scene is a grid of agents ``spacing_m`` apart, each with its own wall ``wall_distance_m`` ahead that
is switched on or off per episode (collision bits and transparency), so every read, observation and
reward is one numpy expression over agents. Scenes are stepped in a thread pool: ``mj_step1``/``mj_step2``
release the GIL, so two scenes use two cores.

Reward columns returned by :meth:`PushRecoveryEnv.step` are ``REWARD_NAMES`` (balance, quality); the
trainer adds the imitation column from the discriminator, which reads ``info["disc_windows"]``, and may split
quality into its terms, ``info["quality_terms"]``.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import mujoco
import numpy as np

from pushstep.body.skeleton import SITE_NAMES, load_humanoid_model, skeleton
from pushstep.learn import rewards as R
from pushstep.learn.angle_focus import sample_angles, sector_of, update_fall_rates
from pushstep.learn.env_config import EnvConfig
from pushstep.learn.features import observation_and_windows, pose_windows, with_lead_leg
from pushstep.learn.observations import (HEADING_FEATURES, LEAD_LEG_FEATURES, LINK_FEATURES, heading_features,
                                         observation, yaw_of)
from pushstep.learn.reference_states import ReferenceStates
from pushstep.learn.sector_curriculum import capped_forces, step_ceilings
from pushstep.physics.contacts import contact_table
from pushstep.physics.measures import (FALL_HEAD_HEIGHT_M, body_velocities, centre_of_pressure, foot_sliding_increment,
                                       kinetic_energy, wrap_angle)
from pushstep.world.layouts import Layout
from pushstep.world.props import Props, wall_ahead
from pushstep.world.push import PushSchedule
from pushstep.world.scene import SceneConfig, build_scene
from pushstep.world.sim import Simulation

REWARD_NAMES = ("balance", "quality")
OBS_FRAMES = 4
DISC_FRAMES = 5
LEAD_STEP_BEFORE_ONSET, LEAD_STEP_AWAITING, LEAD_STEP_DONE = 0, 1, 2
"""Phases of an episode's first step (``EnvConfig.lead_step_reward``, ``EnvConfig.lead_leg_hindsight``)."""
HIDDEN_GROUP = 3
"""Geom group of switched-off walls (not drawn: renderers show groups 0-2 by default)."""
SOLE_SITES = tuple(n for n in SITE_NAMES if "_sole_" in n)


@dataclass
class _Part:
    """One scene and the slice of global agent ids it holds."""

    sim: Simulation
    ids: slice
    wall_geoms: np.ndarray
    wall_contype: int
    wall_conaffinity: int


def _grid(n: int, spacing: float) -> np.ndarray:
    side = int(np.ceil(np.sqrt(n)))
    k = np.arange(n)
    return np.stack([(k % side) * spacing, (k // side) * spacing], axis=1).astype(float)


class PushRecoveryEnv:
    """Batched environment; arrays have a leading axis of ``n_envs`` agents."""

    reward_names = REWARD_NAMES

    def __init__(self, config: EnvConfig | None = None, seed: int = 0, auto_reset: bool = True,
                 reference: ReferenceStates | None = None):
        self.config = cfg = config or EnvConfig()
        if cfg.reference_start_probability > 0 and (reference is None or len(reference) == 0):
            raise ValueError("reference_start_probability > 0 needs reference start states")
        if cfg.reference_pushed_share > 0 and cfg.reference_start_probability > 0 and not reference.pushed.any():
            raise ValueError("reference_pushed_share > 0 needs reference start states under a push "
                             "(clip_states(..., keep_pushed=True) of clips with push metadata)")
        self.reference = reference
        self.rng = np.random.default_rng(seed)
        self.auto_reset = auto_reset
        self.sk = sk = skeleton()
        self.n = cfg.n_envs
        per = cfg.n_envs // cfg.n_scenes
        scene_cfg = SceneConfig(timestep_s=cfg.timestep_s, control_hz=cfg.control_hz, record_contacts=False,
                                recolour_interval_s=1e12)
        self.parts: list[_Part] = []
        for s in range(cfg.n_scenes):
            pos = _grid(per, cfg.spacing_m)
            walls = tuple(wall_ahead(cfg.wall_distance_m, p, 0.0, width=2.5) for p in pos)
            scene = build_scene(Layout(pos, np.zeros(per), "training_grid"), Props(walls=walls), scene_cfg)
            sim = Simulation(scene, PushSchedule.none(per))
            sim.reset()
            geoms = np.array([scene.model.geom(f"wall{k}").id for k in range(per)])
            self.parts.append(_Part(sim, slice(s * per, (s + 1) * per), geoms,
                                    int(scene.model.geom_contype[geoms[0]]), int(scene.model.geom_conaffinity[geoms[0]])))
        self.pool = ThreadPoolExecutor(cfg.n_scenes) if cfg.n_scenes > 1 else None
        self.n_bodies = len(sk.body_names)
        self.obs_dim = (OBS_FRAMES * self.n_bodies * LINK_FEATURES + (HEADING_FEATURES if cfg.observe_heading else 0)
                        + (LEAD_LEG_FEATURES if cfg.observe_lead_leg else 0))
        self.lead_leg_column = self.obs_dim - 1 if cfg.observe_lead_leg else None
        """Index of the preferred leg in the observation (it comes last), or None where it is not observed."""
        self.act_dim = sk.dof
        self.mass = sk.mass
        self.origin = np.concatenate([p.sim.scene.layout.positions for p in self.parts])
        self._feet = [sk.body_index("left_foot"), sk.body_index("right_foot")]
        self.rest_height = _rest_com_height()
        self.force_max = cfg.curriculum_start_N
        self.episode_step = np.zeros(self.n, dtype=int)
        self.max_steps = int(round(cfg.episode_s * cfg.control_hz))
        self.heading0 = np.zeros(self.n)
        self.start_turn = np.zeros(self.n)
        """(N,) |turn| from the start heading at the episode's first frame (radians): the heading offset of a
        turned start, or a turning clip's frame; ``heading_limit_deg`` counts beyond it."""
        self.wall_on = np.zeros(self.n, dtype=bool)
        self.lead_leg = np.ones(self.n)
        """(N,) preferred stepping leg of each agent's episode, +1 left, -1 right (``observe_lead_leg``)."""
        self.lead_step_phase = np.full(self.n, LEAD_STEP_DONE, dtype=np.int8)
        """(N,) where each agent stands in its episode's first step (``lead_step_reward``, ``lead_leg_hindsight``):
        before the push's onset, awaiting the first step after a push on the sagittal line, or done."""
        self.air_steps = np.zeros((self.n, 2), dtype=np.int32)
        """(N, 2) control steps each foot has been off the ground without a break (``lead_step_reward``,
        ``lead_leg_hindsight``)."""
        self.push_force = np.zeros(self.n)
        self.prev_targets = np.tile(sk.neutral_qpos[7:], (self.n, 1))
        """(N, J) PD targets of the last control step (the low-pass state of ``action_smoothing``)."""
        self.unstable_resets = 0
        """Times MuJoCo found a bad acceleration and reset a scene's state (every agent of that scene jumps
        back to the model's initial pose; their results since are invalid)."""
        self._bad_qacc = [0] * len(self.parts)
        self.from_reference = np.zeros(self.n, dtype=bool)
        """The agent's episode started from a reference state."""
        self.had_quiet_onset = np.zeros(self.n, dtype=bool)
        """The quiet onset has acted in the agent's episode (``quiet_onset_in_curriculum``)."""
        self._start_heading = np.full(self.n, np.nan)
        self._heading_offset = np.zeros(self.n)  # set by reset_agents, applied by _start_history
        self._finished = {"fell": 0, "survived": 0}
        self.angle_fall_rate = np.zeros(cfg.angle_focus_sectors)
        """Running fall rate of the pushed episodes per push-direction sector (``angle_focus_*``)."""
        self.sector_force_max = np.full(cfg.angle_focus_sectors, cfg.curriculum_start_N)
        """Force ceiling of each push-direction sector (``sector_curriculum``)."""
        self._sector_fell = np.zeros(cfg.angle_focus_sectors, dtype=int)
        self._sector_survived = np.zeros(cfg.angle_focus_sectors, dtype=int)
        h = DISC_FRAMES
        self.hist_pos = np.zeros((self.n, h, self.n_bodies, 3))
        self.hist_rot = np.zeros((self.n, h, self.n_bodies, 3, 3))
        self.hist_lin = np.zeros((self.n, h, self.n_bodies, 3))
        self.hist_ang = np.zeros((self.n, h, self.n_bodies, 3))
        self.prev_feet = np.zeros((self.n, 2, 3))
        """Foot positions of the previous control step (for sliding)."""
        self.prev_contact = np.zeros((self.n, 2), dtype=bool)
        """Foot contacts of the previous control step."""
        self.state: dict[str, np.ndarray] = {}

    # ----- reading the simulation ---------------------------------------------------------------
    def _read(self, ids: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Everything observations and rewards need (current state, last step's contacts), for global agent
        ``ids`` in increasing order (None: all agents)."""
        parts = []
        for part in self.parts:
            if ids is None:
                parts.append(read_scene(part.sim, self._feet))
                continue
            local = ids[(ids >= part.ids.start) & (ids < part.ids.stop)] - part.ids.start
            if len(local):
                parts.append(read_scene(part.sim, self._feet, local))
        return {k: np.concatenate([d[k] for d in parts]) for k in parts[0]}

    def _histories(self) -> tuple[np.ndarray, ...]:
        return self.hist_pos, self.hist_rot, self.hist_lin, self.hist_ang

    @staticmethod
    def _frame(state: dict[str, np.ndarray]) -> tuple[np.ndarray, ...]:
        return state["pos"], state["rot"], state["lin_vel"], state["ang_vel"]

    def _push_history(self, state: dict[str, np.ndarray]) -> None:
        """Append one control frame to every agent's history."""
        for hist, value in zip(self._histories(), self._frame(state)):
            hist[:, :-1] = hist[:, 1:]
            hist[:, -1] = value

    def observe(self, ids: np.ndarray | None = None) -> np.ndarray:
        """Observations (N, obs_dim) of every agent, or (len(ids), obs_dim) of agents ``ids``."""
        rows = slice(None) if ids is None else ids
        obs = observation(self.hist_pos[rows, -OBS_FRAMES:], self.hist_rot[rows, -OBS_FRAMES:],
                          self.hist_lin[rows, -OBS_FRAMES:], self.hist_ang[rows, -OBS_FRAMES:])
        return self._with_appended_features(obs, rows)

    def _with_appended_features(self, obs: np.ndarray, rows) -> np.ndarray:
        """``obs`` of agents ``rows`` with the heading features and the preferred leg appended where the config
        observes them."""
        extra = []
        if self.config.observe_heading:
            extra.append(heading_features(yaw_of(self.hist_rot[rows, -1, 0]), self.heading0[rows]))
        if self.config.observe_lead_leg:
            extra.append(self.lead_leg[rows, None].astype(np.float32))
        return np.concatenate([obs, *extra], axis=1) if extra else obs

    def _disc_heading_ref(self) -> np.ndarray | None:
        return self.heading0 if self.config.disc_heading else None

    def disc_windows(self) -> np.ndarray:
        """(N, 5, F) discriminator windows of the latest frames."""
        return self._with_disc_lead_leg(pose_windows(self.hist_pos, self.hist_rot, self._disc_heading_ref()))

    def _with_disc_lead_leg(self, windows: np.ndarray) -> np.ndarray:
        return with_lead_leg(windows, self.lead_leg) if self.config.disc_lead_leg else windows

    def _observe_all(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`observe` and :meth:`disc_windows` of every agent, computed together."""
        obs, windows = observation_and_windows(self.hist_pos, self.hist_rot, self.hist_lin, self.hist_ang, OBS_FRAMES,
                                               self._disc_heading_ref())
        return self._with_appended_features(obs, slice(None)), self._with_disc_lead_leg(windows)

    # ----- episodes ----------------------------------------------------------------------------
    def _force_range(self) -> tuple[float, float]:
        """[lo, high] of the curriculum's force draw now."""
        cfg = self.config
        span = cfg.curriculum_final_N - cfg.curriculum_start_N
        progress = 1.0 if span <= 0 else np.clip((self.force_max - cfg.curriculum_start_N) / span, 0.0, 1.0)
        lo = float(progress * cfg.push_force_N[0])
        return lo, max(self.force_max, lo)

    def _sample_pushes(self, count: int) -> dict[str, np.ndarray]:
        cfg, rng = self.config, self.rng
        lo, high = self._force_range()
        force = rng.uniform(lo, high, count) * (rng.random(count) >= cfg.no_push_probability)
        share = cfg.angle_focus_share if self.force_max >= cfg.angle_focus_from_N else 0.0
        angle = sample_angles(rng, count, *cfg.push_angle_deg, self.angle_fall_rate, share, cfg.angle_focus_floor)
        return {"angle": angle, "force": force,
                "duration": rng.uniform(*cfg.push_duration_s, count), "onset": rng.uniform(*cfg.push_onset_s, count),
                "wall": rng.random(count) < cfg.wall_probability}

    def reset_agents(self, ids: np.ndarray, pushes: dict[str, np.ndarray] | None = None,
                     noise: bool = True) -> None:
        """Start new episodes for global agent ``ids``: neutral pose (+ joint noise), a new push, wall on/off.
        ``pushes`` (keys angle, force, duration, onset, wall, optionally lead_leg; arrays like ``ids``) overrides
        the sampling."""
        ids = np.asarray(ids, dtype=int)
        if len(ids) == 0:
            return
        sk, cfg = self.sk, self.config
        p = pushes if pushes is not None else self._sample_pushes(len(ids))
        from_ref = np.zeros(len(ids), dtype=bool)
        ref_idx = np.zeros(len(ids), dtype=int)
        clip_push = np.zeros(len(ids), dtype=bool)
        if pushes is None and cfg.reference_start_probability > 0:
            from_ref = self.rng.random(len(ids)) < cfg.reference_start_probability
            ref_idx = self.rng.integers(len(self.reference), size=len(ids))
            turning, pushed = self.reference.turning, self.reference.pushed
            plain_rows = np.flatnonzero(~pushed)
            if cfg.reference_turn_share > 0 and turning is not None and turning.any() and not turning.all():
                turn_rows, other_rows = np.flatnonzero(turning & ~pushed), np.flatnonzero(~turning & ~pushed)
                pick_turn = self.rng.random(len(ids)) < cfg.reference_turn_share
                ref_idx = np.where(pick_turn, turn_rows[self.rng.integers(len(turn_rows), size=len(ids))],
                                   other_rows[self.rng.integers(len(other_rows), size=len(ids))])
            elif pushed.any():
                ref_idx = plain_rows[self.rng.integers(len(plain_rows), size=len(ids))]
            p = {**p, "wall": np.where(from_ref, self.reference.wall[ref_idx], p["wall"])}
            if pushed.any():
                p = self._continue_reference_pushes(p, from_ref, ref_idx, ids)
                ref_idx, clip_push = p.pop("ref_idx"), p.pop("moved")
        symmetric = np.zeros(len(ids), dtype=bool)
        if pushes is None and cfg.symmetric_start_share > 0:
            symmetric = (self.rng.random(len(ids)) < cfg.symmetric_start_share) & ~from_ref
            p = {**p, "angle": np.where(symmetric, 180.0 * self.rng.integers(2, size=len(ids)), p["angle"]),
                 "wall": np.where(symmetric, False, p["wall"])}
        if pushes is None and cfg.sector_curriculum:
            sector = sector_of(p["angle"], *cfg.push_angle_deg, cfg.angle_focus_sectors)
            capped = capped_forces(p["force"], *self._force_range(), self.sector_force_max[sector])
            p = {**p, "force": np.where(clip_push, p["force"], capped)}
        for part in self.parts:
            start = part.ids.start
            mask = (ids >= start) & (ids < part.ids.stop)
            if not mask.any():
                continue
            local = ids[mask] - start
            sim, scene = part.sim, part.sim.scene
            data, index = scene.data, scene.index
            qpos = np.tile(sk.neutral_qpos, (len(local), 1))
            qvel = np.zeros((len(local), sk.dof + 6))
            ref_rows, rows = ref_idx[mask][from_ref[mask]], from_ref[mask]
            if rows.any():
                qpos[rows] = self.reference.qpos[ref_rows]
                qvel[rows] = self.reference.qvel[ref_rows]
            qpos[:, :2] += scene.layout.positions[local]
            if noise and cfg.joint_noise_rad > 0:
                low, high = sk.joint_range.T
                jitter = self.rng.normal(0, cfg.joint_noise_rad, (len(local), sk.dof)) * ~symmetric[mask, None]
                qpos[:, 7:] = np.clip(qpos[:, 7:] + jitter, low, high)
            data.qpos[index.qpos[local]] = qpos
            data.qvel[index.qvel[local]] = qvel
            data.ctrl[index.actuator[local]] = qpos[:, 7:]
            self.prev_targets[ids[mask]] = qpos[:, 7:]
            data.xfrc_applied[index.body[local]] = 0.0
            scene.reinstate(local)
            sim.applied_impulse[local] = 0.0
            pushes_ = sim.pushes
            pushes_.angle_deg[local] = p["angle"][mask]
            pushes_.force_N[local] = p["force"][mask]
            pushes_.duration_s[local] = p["duration"][mask]
            pushes_.onset_s[local] = data.time + p["onset"][mask]
            wall = np.asarray(p["wall"][mask], bool)
            geoms = part.wall_geoms[local]
            scene.model.geom_contype[geoms] = np.where(wall, part.wall_contype, 0)
            scene.model.geom_conaffinity[geoms] = np.where(wall, part.wall_conaffinity, 0)
            scene.model.geom_group[geoms] = np.where(wall, 0, HIDDEN_GROUP)
            mujoco.mj_step1(scene.model, data)
        self.episode_step[ids] = 0
        self.from_reference[ids] = from_ref
        self.had_quiet_onset[ids] = False
        self._start_heading[ids] = np.nan
        if from_ref.any():
            self._start_heading[ids[from_ref]] = self.reference.heading0[ref_idx[from_ref]]
        self._heading_offset[ids] = 0.0
        if pushes is None and cfg.heading_offset_probability > 0:
            moved = (self.rng.random(len(ids)) < cfg.heading_offset_probability) & ~from_ref & ~symmetric
            angle = np.radians(cfg.heading_offset_deg) * self.rng.uniform(-1.0, 1.0, len(ids))
            self._heading_offset[ids[moved]] = angle[moved]
        self.wall_on[ids] = p["wall"]
        self.push_force[ids] = p["force"]
        if cfg.observe_lead_leg:
            self.lead_leg[ids] = p["lead_leg"] if "lead_leg" in p else self.rng.choice([-1.0, 1.0], len(ids))
        self.air_steps[ids] = 0
        self.lead_step_phase[ids] = np.where((np.asarray(p["force"]) > 0) & ~from_ref, LEAD_STEP_BEFORE_ONSET,
                                             LEAD_STEP_DONE)

    def _continue_reference_pushes(self, p: dict[str, np.ndarray], from_ref: np.ndarray, ref_idx: np.ndarray,
                                   ids: np.ndarray) -> dict[str, np.ndarray]:
        """``p`` with ``reference_pushed_share`` of the reference starts moved to frames under a clip's push,
        whose push they continue from the first step (angle relative to the agent's layout heading); the rows
        chosen are returned under ``ref_idx``, and which starts were moved under ``moved``."""
        ref, share = self.reference, self.config.reference_pushed_share
        push_rows = np.flatnonzero(ref.pushed)
        moved = from_ref & (self.rng.random(len(ids)) < share)
        ref_idx = np.where(moved, push_rows[self.rng.integers(len(push_rows), size=len(ids))], ref_idx)
        heading = np.degrees(np.concatenate([part.sim.scene.layout.headings for part in self.parts]))[ids]
        return {**p, "ref_idx": ref_idx, "moved": moved,
                "angle": np.where(moved, ref.push_angle_deg[ref_idx] - heading, p["angle"]),
                "force": np.where(moved, ref.push_force_N[ref_idx], p["force"]),
                "duration": np.where(moved, ref.push_left_s[ref_idx], p["duration"]),
                "onset": np.where(moved, 0.0, p["onset"]),
                "wall": np.where(moved, ref.wall[ref_idx], p["wall"])}

    def push_status(self) -> dict[str, np.ndarray]:
        """Per agent: ``angle_deg`` of its episode's push (from the layout heading, 0 here), ``force_N``,
        ``started``: the push has begun (it may have ended since), and ``to_onset_s``: seconds until its onset
        (negative once begun)."""
        angle, force, started, to_onset = [], [], [], []
        for part in self.parts:
            pushes, now = part.sim.pushes, part.sim.scene.data.time
            angle.append(pushes.angle_deg.copy())
            force.append(pushes.force_N.copy())
            started.append((now + 1e-9 >= pushes.onset_s) & (pushes.force_N > 0))
            to_onset.append(pushes.onset_s - now)
        return {"angle_deg": np.concatenate(angle), "force_N": np.concatenate(force),
                "started": np.concatenate(started), "to_onset_s": np.concatenate(to_onset)}

    def _sagittal(self, push_angle_deg: np.ndarray, heading: np.ndarray) -> np.ndarray:
        """The pushes within ``lead_step_sector_deg`` of straight in front of or behind ``heading`` (radians)."""
        relative = np.radians(push_angle_deg) - heading
        return np.abs(np.sin(relative)) <= np.sin(np.radians(self.config.lead_step_sector_deg)) + 1e-9

    def exploration_scale(self) -> np.ndarray:
        """(N,) multiplier of the exploration std for the next action (``EnvConfig.quiet_onset_scale``): the
        scale for agents of neutral starts pushed within ``lead_step_sector_deg`` of the sagittal line, from
        ``quiet_onset_lead_s`` before the onset until their first step; 1 elsewhere."""
        scale = np.ones(self.n, dtype=np.float32)
        scale[self._quiet()] = self.config.quiet_onset_scale
        return scale

    def _quiet(self) -> np.ndarray:
        """(N,) the quiet onset acts on the agent's next action."""
        cfg = self.config
        if cfg.quiet_onset_scale >= 1.0 or self.force_max < cfg.quiet_onset_from_N:
            return np.zeros(self.n, dtype=bool)
        status = self.push_status()
        sagittal = self._sagittal(status["angle_deg"], self.state["heading"])
        soon = status["to_onset_s"] <= cfg.quiet_onset_lead_s + 1e-9
        before = (self.lead_step_phase == LEAD_STEP_BEFORE_ONSET) & sagittal & soon
        return before | (self.lead_step_phase == LEAD_STEP_AWAITING)

    def retire(self, ids: np.ndarray) -> None:
        """Take global agent ``ids`` out of the physics until their next reset (:meth:`Scene.retire`)."""
        ids = np.asarray(ids, dtype=int)
        for part in self.parts:
            mask = (ids >= part.ids.start) & (ids < part.ids.stop)
            if mask.any():
                part.sim.scene.retire(ids[mask] - part.ids.start)

    def reset(self, pushes: dict[str, np.ndarray] | None = None, noise: bool = True) -> np.ndarray:
        """Start new episodes for every agent; returns observations (N, obs_dim)."""
        self.reset_agents(np.arange(self.n), pushes, noise)
        self.state = self._read()
        self._start_history(np.arange(self.n), self.state)
        return self.observe()

    def _start_history(self, ids: np.ndarray, fresh: dict[str, np.ndarray]) -> None:
        """Fill the whole history of agents ``ids`` with their first frame ``fresh`` (rows like ``ids``) and
        start their heading and foot bookkeeping; the other agents' histories are left as they are."""
        for hist, value in zip(self._histories(), self._frame(fresh)):
            hist[ids] = value[:, None]
        start = self._start_heading[ids]
        self.heading0[ids] = np.where(np.isnan(start), fresh["heading"], start) - self._heading_offset[ids]
        self.start_turn[ids] = np.abs(wrap_angle(fresh["heading"] - self.heading0[ids]))
        self.prev_feet[ids] = fresh["foot_pos"]
        self.prev_contact[ids] = fresh["foot_contact"]

    # ----- stepping ----------------------------------------------------------------------------
    def targets(self, actions: np.ndarray) -> np.ndarray:
        shift = self.config.lead_leg_weight_shift_rad
        offset = lead_leg_stance_offset(self.lead_leg, shift) if shift > 0 else 0.0
        return targets_from_actions(actions, self.config.action_scale, offset)

    def step(self, actions: np.ndarray):
        """Apply normalised actions (N, J); returns ``obs, rewards (N, 2), terminated, truncated, info``.

        ``terminated``: the agent fell, or turned past ``heading_limit_deg``. ``info``: ``disc_windows`` (N, 5,
        F) of the step just taken (before any reset), ``final_obs`` (N, obs_dim) the observation before the
        reset (meaningful where truncated), and per-agent measures (``com``, ``com_velocity``,
        ``kinetic_energy``, ``sliding_m``, ``heading_dev``, ``foot_contact`` (N, 2), ``fallen``, ``turned``:
        past the heading limit while still standing)."""
        actions = np.asarray(actions, dtype=float)
        if actions.shape != (self.n, self.act_dim) or not np.isfinite(actions).all():
            raise ValueError(f"step: actions must be finite, of shape ({self.n}, {self.act_dim}); got shape "
                             f"{actions.shape}{'' if np.isfinite(actions).all() else ' with non-finite values'}")
        if not self.config.quiet_onset_in_curriculum:
            self.had_quiet_onset |= self._quiet()
        targets = self.targets(actions)
        targets = low_pass(self.prev_targets, targets, self.config.action_smoothing)
        self.prev_targets = targets
        for part in self.parts:
            part.sim.set_targets(targets[part.ids])
        if self.pool is None:
            self.parts[0].sim.control_step()
        else:
            list(self.pool.map(lambda part: part.sim.control_step(), self.parts))
        for k, part in enumerate(self.parts):
            count = int(part.sim.scene.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)
            self.unstable_resets += count > self._bad_qacc[k]
            self._bad_qacc[k] = count
        state = self._read()
        self._push_history(state)
        self.episode_step += 1
        rewards, measures = self._rewards(state)
        self.prev_feet = state["foot_pos"].copy()
        self.prev_contact = state["foot_contact"].copy()
        fallen = measures["fallen"]
        limit = np.deg2rad(self.config.heading_limit_deg)
        # beyond the turn it started with: a start turned past the limit must not end at once
        turned = (measures["heading_dev"] > limit + self.start_turn) & ~fallen if limit > 0 else np.zeros(self.n, bool)
        terminated = fallen | turned
        truncated = (self.episode_step >= self.max_steps) & ~terminated
        obs, windows = self._observe_all()
        info = {"disc_windows": windows, "final_obs": obs, **measures, "turned": turned,
                "push_force": self.push_force.copy(), "wall": self.wall_on.copy()}
        done = terminated | truncated
        pushed = (self.push_force > 0) & ~self.from_reference
        counted = pushed & ~self.had_quiet_onset
        self._finished["fell"] += int((terminated & counted).sum())  # the curriculum counts a turn-out as failed
        self._finished["survived"] += int((truncated & counted).sum())
        ended = (terminated | truncated) & pushed
        if ended.any():
            cfg = self.config
            sector = sector_of(self.push_status()["angle_deg"][ended], *cfg.push_angle_deg, cfg.angle_focus_sectors)
            self.angle_fall_rate = update_fall_rates(self.angle_fall_rate, sector, terminated[ended],
                                                     cfg.angle_focus_memory)
            if cfg.sector_curriculum:
                in_count = counted[ended]
                np.add.at(self._sector_fell, sector[in_count & terminated[ended]], 1)
                np.add.at(self._sector_survived, sector[in_count & truncated[ended]], 1)
        if self.auto_reset and done.any():
            ids = np.flatnonzero(done)
            self.reset_agents(ids)
            fresh = self._read(ids)
            self._start_history(ids, fresh)
            state = {k: v.copy() for k, v in state.items()}  # info's measures hold the pre-reset arrays
            for k, v in fresh.items():
                state[k][ids] = v
            obs = obs.copy()  # info["final_obs"] keeps the observation before the reset
            obs[ids] = self.observe(ids)
        self.state = state
        return obs, rewards, terminated, truncated, info

    def _rewards(self, s: dict[str, np.ndarray]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        rc = self.config.rewards
        bos = R.support_centre(s["sole_centres"], s["foot_contact"])
        balance = R.r_balance(s["com"], R.com_target(bos, self.rest_height), s["cop"], R.cop_target(
            s["com"], self.mass * s["com_vel"], s["ang_mom"], s["fz"], self.mass, rc), s["cop_valid"])
        stance_gap = None  # the hull distance costs milliseconds a step: only where a reward uses it
        if rc.needs_stance_gap:
            stance_gap = R.stance_capture_gap(s["com"], s["com_vel"], s["sole_corners"], s["foot_contact"])
            balance = balance - R.capture_penalty(stance_gap, rc)
        sliding = foot_sliding_increment(self.prev_feet, s["foot_pos"], self.prev_contact, s["foot_contact"])
        internal = R.internal_kinetic_energy(s["kinetic_energy"], self.mass, s["com_vel"])
        # self.state is the state this step started from (for agents reset last step: their fresh start)
        terms = R.quality_terms(sliding, s["heading"], self.heading0, internal, rc, self.state["heading"])
        awaiting, leg, relabel = np.zeros(self.n, bool), np.zeros(self.n), np.zeros(self.n)
        if self.config.lead_step_reward > 0 or self.config.lead_leg_hindsight or self.config.quiet_onset_scale < 1:
            awaiting, events, leg = self._first_step(s)
            terms[:, 0] += self.config.lead_step_reward * events
            if self.config.lead_leg_hindsight:
                relabel = np.where((leg != 0) & (leg != self.lead_leg), leg, 0.0)
                self.lead_leg = np.where(relabel != 0, relabel, self.lead_leg)
        quality = R.quality_of_terms(terms, rc)
        fallen = (s["head_height"] < FALL_HEAD_HEIGHT_M) | s["nonfoot_ground"]
        heading_dev = np.abs(wrap_angle(s["heading"] - self.heading0))
        measures = {"com": s["com"] - np.c_[self.origin, np.zeros(self.n)], "com_velocity": s["com_vel"],
                    "kinetic_energy": s["kinetic_energy"], "sliding_m": sliding, "heading_dev": heading_dev,
                    "fallen": fallen, "balance": balance, "quality": quality, "quality_terms": terms,
                    "foot_contact": s["foot_contact"], "lead_awaiting": awaiting, "lead_first_step": leg,
                    "lead_leg_relabel": relabel}
        if stance_gap is not None:
            measures["stance_capture_gap_m"] = stance_gap
        return np.stack([balance, quality], axis=1).astype(np.float32), measures

    def _first_step(self, s: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """This step's (awaiting, :func:`~pushstep.learn.rewards.first_step_events`,
        :func:`~pushstep.learn.rewards.first_step_leg`), advancing ``lead_step_phase``: ``awaiting`` marks the
        agents that were awaiting their first step during it."""
        status = self.push_status()
        onset = (self.lead_step_phase == LEAD_STEP_BEFORE_ONSET) & status["started"]
        if onset.any():
            sagittal = self._sagittal(status["angle_deg"][onset], s["heading"][onset])
            self.lead_step_phase[onset] = np.where(sagittal, LEAD_STEP_AWAITING, LEAD_STEP_DONE)
        awaiting = self.lead_step_phase == LEAD_STEP_AWAITING
        self.air_steps = np.where(s["foot_contact"], 0, self.air_steps + 1).astype(np.int32)
        min_air = max(1, int(round(self.config.lead_step_air_s * self.config.control_hz)))
        events = R.first_step_events(self.air_steps, min_air, self.lead_leg, awaiting)
        self.lead_step_phase[events != 0] = LEAD_STEP_DONE
        return awaiting, events, R.first_step_leg(self.air_steps, min_air, awaiting)

    # ----- curriculum --------------------------------------------------------------------------
    def update_curriculum(self) -> float:
        """Once ``curriculum_episodes`` pushed episodes have finished, move F_max one step up (survival >=
        threshold) or down (survival < lower) and start counting again. Returns the survival rate of the
        episodes counted so far (NaN if none)."""
        cfg = self.config
        fell, ok = self._finished["fell"], self._finished["survived"]
        if fell + ok == 0:
            return float("nan")
        rate = ok / (fell + ok)
        if fell + ok >= cfg.curriculum_episodes:
            if rate >= cfg.curriculum_threshold:
                self.force_max = min(self.force_max + cfg.curriculum_step_N, cfg.curriculum_final_N)
            elif rate < cfg.curriculum_lower:
                self.force_max = max(self.force_max - cfg.curriculum_step_N, cfg.curriculum_start_N)
            self._finished = {"fell": 0, "survived": 0}
        if cfg.sector_curriculum:
            self.sector_force_max, self._sector_fell, self._sector_survived = step_ceilings(
                self.sector_force_max, self._sector_fell, self._sector_survived, cfg.sector_curriculum_episodes,
                cfg.curriculum_threshold, cfg.curriculum_lower, cfg.curriculum_step_N, cfg.curriculum_start_N,
                cfg.curriculum_final_N)
        return rate

    def sector_force_ceiling(self) -> np.ndarray:
        """Per push-direction sector, the highest force a sampled push can have now (F_max where
        ``sector_curriculum`` is off)."""
        lo, high = self._force_range()
        if not self.config.sector_curriculum:
            return np.full(len(self.sector_force_max), high)
        return np.clip(self.sector_force_max, lo, high)

    # ----- exact checkpointing -----------------------------------------------------------------
    def get_state(self) -> dict:
        sims = []
        for part in self.parts:
            d, m, pu = part.sim.scene.data, part.sim.scene.model, part.sim.pushes
            sims.append({"qpos": d.qpos.copy(), "qvel": d.qvel.copy(), "ctrl": d.ctrl.copy(), "time": d.time,
                         "act": d.act.copy(), "qacc_warmstart": d.qacc_warmstart.copy(),
                         "xfrc": d.xfrc_applied.copy(), "impulse": part.sim.applied_impulse.copy(),
                         "push": [pu.angle_deg.copy(), pu.force_N.copy(), pu.onset_s.copy(), pu.duration_s.copy()],
                         "contype": m.geom_contype.copy(), "conaffinity": m.geom_conaffinity.copy(),
                         "group": m.geom_group.copy()})
        keep = ("force_max", "angle_fall_rate", "episode_step", "heading0", "start_turn", "wall_on", "push_force",
                "lead_leg", "lead_step_phase", "air_steps", "from_reference", "had_quiet_onset", "_finished",
                "sector_force_max", "_sector_fell", "_sector_survived",
                "hist_pos", "hist_rot", "hist_lin", "hist_ang", "prev_feet", "prev_contact", "prev_targets", "state")
        return {"sims": sims, "rng": self.rng.bit_generator.state,
                **{k: _copy(getattr(self, k)) for k in keep}}

    def set_state(self, state: dict) -> None:
        for part, s in zip(self.parts, state["sims"]):
            d, m, pu = part.sim.scene.data, part.sim.scene.model, part.sim.pushes
            d.qpos[:], d.qvel[:], d.ctrl[:], d.act[:] = s["qpos"], s["qvel"], s["ctrl"], s["act"]
            d.time = s["time"]
            d.qacc_warmstart[:], d.xfrc_applied[:] = s["qacc_warmstart"], s["xfrc"]
            part.sim.applied_impulse[:] = s["impulse"]
            for arr, value in zip((pu.angle_deg, pu.force_N, pu.onset_s, pu.duration_s), s["push"]):
                arr[:] = value
            m.geom_contype[:], m.geom_conaffinity[:] = s["contype"], s["conaffinity"]
            m.geom_group[:] = s["group"] if "group" in s else np.where(s["rgba"][:, 3] == 0, HIDDEN_GROUP, m.geom_group)
            # Recompute the step-1 quantities and this state's contacts (forces of the saved step are lost;
            # nothing reads them before the next step).
            mujoco.mj_forward(m, d)
            mujoco.mj_step1(m, d)
            part.sim.last_contacts = contact_table(part.sim.scene)
        self.rng.bit_generator.state = state["rng"]
        if "sector_force_max" not in state:  # saved before the sector curriculum: its ceilings start at F_max
            self.sector_force_max = np.full(len(self.sector_force_max), float(state["force_max"]))
        if "prev_targets" not in state:  # saved before the low-pass existed: the scene's controls are the targets
            self.prev_targets = np.concatenate([p.sim.scene.data.ctrl[p.sim.scene.index.actuator] for p in self.parts])
        for k, v in state.items():
            if k not in ("sims", "rng"):
                setattr(self, k, _copy(v))

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown()


def low_pass(previous: np.ndarray, targets: np.ndarray, smoothing: float) -> np.ndarray:
    """``EnvConfig.action_smoothing``'s filter: smoothing * previous + (1 - smoothing) * targets."""
    return targets if smoothing == 0.0 else smoothing * previous + (1.0 - smoothing) * targets


def targets_from_actions(actions: np.ndarray, action_scale: float = 1.0, offset: np.ndarray | float = 0.0) -> np.ndarray:
    """PD targets (..., J): neutral pose + clip(action, -1, 1) * scale * half joint range (+ ``offset``, radians),
    clipped to the range."""
    sk = skeleton()
    low, high = sk.joint_range.T
    return np.clip(sk.neutral_qpos[7:] + np.clip(actions, -1.0, 1.0) * action_scale * sk.action_scale + offset,
                   low, high)


_WEIGHT_SHIFT_SIGNS = {"left_hip_abd": 1.0, "right_hip_abd": -1.0, "left_ankle_inv": -1.0, "right_ankle_inv": 1.0}


def lead_leg_stance_offset(lead_leg: np.ndarray, shift_rad: float) -> np.ndarray:
    """(N, J) PD-target offsets of ``EnvConfig.lead_leg_weight_shift_rad``: for a preferred leg +1 (left) the
    pelvis moves over the right foot, for -1 over the left (the mirror image)."""
    sk = skeleton()
    signs = np.zeros(len(sk.joint_names))
    for name, sign in _WEIGHT_SHIFT_SIGNS.items():
        signs[sk.joint_names.index(name)] = sign
    return np.asarray(lead_leg, float)[:, None] * shift_rad * signs


def _copy(value):
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, dict):
        return {k: _copy(v) for k, v in value.items()}
    return value


def _rest_com_height() -> float:
    model = load_humanoid_model()
    data = mujoco.MjData(model)
    data.qpos[:] = skeleton().neutral_qpos
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    return float(data.subtree_com[1, 2])


def read_scene(sim: Simulation, feet: list[int], agents: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Link states, CoM, momenta, foot contacts and CoP of the agents of one simulation (current state,
    contacts of its last physics step); ``agents``: local indices in increasing order (None: all)."""
    scene, data, model, index = sim.scene, sim.scene.data, sim.scene.model, sim.scene.index
    n = scene.n_agents
    rows = np.arange(n) if agents is None else np.asarray(agents, dtype=int)
    m = len(rows)
    bodies = index.body[rows]
    rot = data.xmat[bodies].reshape(m, -1, 3, 3)
    omega, v = body_velocities(data.cvel[bodies], data.xipos[bodies], data.subtree_com[index.root_body[rows]][:, None, :])
    contacts = sim.last_contacts
    foot_contact = np.zeros((n, 2), dtype=bool)
    nonfoot = np.zeros(n, dtype=bool)
    cop = np.zeros((n, 3))
    fz = np.zeros(n)
    if contacts is not None and contacts.count:
        on_floor = (contacts.geom == scene.floor_geom).any(axis=1)
        agent = contacts.agent.max(axis=1)
        local_body = np.where(contacts.agent[:, 0] >= 0, contacts.body[:, 0], contacts.body[:, 1])
        is_left, is_right = local_body == feet[0], local_body == feet[1]
        hits = on_floor & (agent >= 0) & (is_left | is_right) & (contacts.normal_force > 1e-6)
        cop, fz = centre_of_pressure(contacts.position[hits], contacts.normal_force[hits], agent[hits], n)
        foot_contact[agent[hits], is_right[hits].astype(int)] = True
        nonfoot[agent[on_floor & (agent >= 0) & ~(is_left | is_right)]] = True
    soles = np.stack([data.site_xpos[index.site[name][rows]] for name in SOLE_SITES], axis=1)  # (m, 8, 3)
    sole_centres = np.stack([soles[:, :4, :2].mean(axis=1), soles[:, 4:, :2].mean(axis=1)], axis=1)
    energy = kinetic_energy(model.body_mass[bodies], model.body_inertia[bodies], v, omega,
                            data.ximat[bodies].reshape(m, -1, 3, 3))
    return {"pos": data.xpos[bodies], "rot": rot, "lin_vel": v, "ang_vel": omega,
            "com": data.sensordata[index.sensor_com[rows]], "com_vel": data.sensordata[index.sensor_linvel[rows]],
            "ang_mom": data.sensordata[index.sensor_angmom[rows]], "cop": cop[rows], "cop_valid": fz[rows] > 1e-6,
            "fz": fz[rows], "foot_contact": foot_contact[rows], "nonfoot_ground": nonfoot[rows],
            "sole_centres": sole_centres, "sole_corners": soles.reshape(m, 2, 4, 3),
            "foot_pos": data.xpos[bodies[:, feet]],
            "kinetic_energy": energy, "heading": yaw_of(rot[:, 0]),
            "head_height": data.site_xpos[index.site["head_top"][rows], 2]}
