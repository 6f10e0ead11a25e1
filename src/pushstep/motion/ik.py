"""Whole-body inverse kinematics for the legs: put the soles where the step plan says and the CoM where
the pendulum says, by damped least squares on MuJoCo Jacobians.

Only the root (6 DoF) and the 12 leg hinges move; the trunk, head and arms are set by the caller.
Each Gauss-Newton step is a bounded linear least-squares problem (scipy's BVLS): joint limits and a
trust region are box bounds, so a leg at its limit hands the work to the other joints.
"""
from __future__ import annotations

from dataclasses import dataclass

import math

import mujoco
import numpy as np
from scipy.optimize import lsq_linear

from pushstep.body.skeleton import load_humanoid_model, skeleton

LEG_PREFIXES = ("left_hip", "left_knee", "left_ankle", "right_hip", "right_knee", "right_ankle")
# Points on the sole in the foot body frame (from humanoid.xml): centre of the sole and toe line.
SOLE_CENTRE = np.array([0.073, 0.0, -0.068])
TOE_LINE = np.array([0.206, 0.0, -0.068])


@dataclass(frozen=True)
class IKConfig:
    """Weights and stopping rule of the solver (weights multiply residuals, metres or radians)."""

    foot_weight: float = 100.0
    """Sole position and orientation (hard task)."""
    com_weight: float = 20.0
    """Horizontal CoM (below the feet: where the pendulum asks for an unreachable CoM, the feet stay
    put and the CoM gives way)."""
    pelvis_height_weight: float = 0.5
    """Pelvis height toward its target (soft: lets the pelvis drop when a leg must reach)."""
    pelvis_orientation_weight: float = 1.5
    """Pelvis orientation toward upright with the given yaw (soft)."""
    posture_weight: float = 0.05
    """Leg joints toward their quiet-stance angles (regulariser)."""
    heel_up_weight: float = 0.05
    """Weight that keeps a pivoting foot flat while the heel need not lift."""
    damping: float = 1e-4
    """Levenberg-Marquardt damping."""
    max_step: float = 0.1
    """Largest change of any coordinate per iteration (rad or m)."""
    iterations: int = 60
    """Maximum iterations per frame."""
    step_tolerance: float = 1e-6
    """Stop when no coordinate moves more than this (a compromise between soft tasks was reached)."""


@dataclass
class FootTask:
    """Where one foot must be: ``point`` (foot frame) at ``target`` (world), oriented ``rotation``.

    With ``heel_up`` the foot may pitch about its toe line (heel rising, never sinking): the point is
    then the toe line and the pitch residual is active only when the heel would go below the pivot.
    """

    point: np.ndarray
    target: np.ndarray
    rotation: np.ndarray
    heel_up: bool = False
    rotation_weight: float = 1.0
    """Scale of the orientation residual (a swing foot in mid-air may tilt)."""
    position_weight: float = 1.0
    """Scale of the position residual (a swing foot in mid-air need not follow its arc exactly)."""


def yaw_pitch_matrix(yaw: float, pitch: float = 0.0) -> np.ndarray:
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1.0]])
    ry = np.array([[cp, 0, sp], [0, 1.0, 0], [-sp, 0, cp]])
    return rz @ ry


def rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """World-frame rotation vector taking ``current`` to ``target`` (3x3 matrices)."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, (target @ current.T).ravel())
    vec = np.empty(3)
    mujoco.mju_quat2Vel(vec, quat, 1.0)
    return vec


class LegIK:
    """Solver bound to one model; call :meth:`solve` frame after frame with warm starts."""

    def __init__(self, cfg: IKConfig = IKConfig(), model: mujoco.MjModel | None = None):
        self.cfg = cfg
        self.model = load_humanoid_model() if model is None else model
        self.data = mujoco.MjData(self.model)
        sk = skeleton()
        m = self.model
        self.leg_joints = np.array([i for i, n in enumerate(sk.joint_names) if n.startswith(LEG_PREFIXES)])
        self.dofs = np.concatenate([np.arange(6), 6 + self.leg_joints])
        self.leg_qpos = 7 + self.leg_joints
        self.lower = sk.joint_range[self.leg_joints, 0] + 1e-4
        self.upper = sk.joint_range[self.leg_joints, 1] - 1e-4
        self.rest = sk.neutral_qpos[self.leg_qpos].copy()
        self.reference = self.rest.copy()
        self.foot_ids = [m.body("left_foot").id, m.body("right_foot").id]
        self.pelvis_id = m.body("pelvis").id
        self._jacp = np.zeros((3, m.nv))
        self._jacr = np.zeros((3, m.nv))

    def _forward(self, qpos: np.ndarray) -> None:
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)

    def _rows(self, feet: list[FootTask], com_xy: np.ndarray, pelvis_z: float, pelvis_rot: np.ndarray):
        m, d, cfg = self.model, self.data, self.cfg
        res, jac, hard = [], [], []
        for body, task in zip(self.foot_ids, feet):
            rot = d.xmat[body].reshape(3, 3)
            world_point = d.xpos[body] + rot @ task.point
            mujoco.mj_jac(m, d, self._jacp, self._jacr, world_point, body)
            err_p = task.target - world_point
            err_r = rotation_error(task.rotation, rot)
            jr = self._jacr[:, self.dofs]
            if task.heel_up:
                # Express in the target frame: component 1 is pitch; current pitch = -err[1].
                err_r, jr = task.rotation.T @ err_r, task.rotation.T @ jr
                w_r = np.array([1.0, 1.0, 1.0 if err_r[1] > 0 else cfg.heel_up_weight]) * cfg.foot_weight
                hard.append(np.abs(err_r[[0, 2]]))
                hard.append([max(err_r[1], 0.0)])
            else:
                w_r = np.full(3, cfg.foot_weight * task.rotation_weight)
                if task.rotation_weight >= 1.0:
                    hard.append(np.abs(err_r))
            w_p = cfg.foot_weight * task.position_weight
            res += [w_p * err_p, w_r * err_r]
            jac += [w_p * self._jacp[:, self.dofs], w_r[:, None] * jr]
            if task.position_weight >= 1.0:
                hard.append(np.abs(err_p))
        mujoco.mj_jacSubtreeCom(m, d, self._jacp, 1)
        err_c = com_xy - d.subtree_com[1, :2]
        res.append(cfg.com_weight * err_c)
        jac.append(cfg.com_weight * self._jacp[:2, self.dofs])
        mujoco.mj_jacBody(m, d, self._jacp, self._jacr, self.pelvis_id)
        res.append(cfg.pelvis_height_weight * np.array([pelvis_z - d.xpos[self.pelvis_id, 2]]))
        jac.append(cfg.pelvis_height_weight * self._jacp[2:3, self.dofs])
        res.append(cfg.pelvis_orientation_weight * rotation_error(pelvis_rot, d.xmat[self.pelvis_id].reshape(3, 3)))
        jac.append(cfg.pelvis_orientation_weight * self._jacr[:, self.dofs])
        posture = np.zeros((len(self.leg_joints), len(self.dofs)))
        posture[:, 6:] = np.eye(len(self.leg_joints))
        res.append(cfg.posture_weight * (self.reference - d.qpos[self.leg_qpos]))
        jac.append(cfg.posture_weight * posture)
        return np.concatenate(res), np.vstack(jac), float(np.concatenate([np.ravel(h) for h in hard]).max())

    def leg_reference(self, feet: list[FootTask], com_xy: np.ndarray, pelvis_z: float) -> np.ndarray:
        """Planar two-link leg angles that put each ankle under its sole target with the foot flat:
        a prior for the posture term that keeps the solver out of folded-leg minima (a backward step
        must extend the hip, not flex it)."""
        ref = self.rest.copy()
        thigh, shank = 0.429, 0.431
        for leg, (side, task) in enumerate(zip((1.0, -1.0), feet)):
            ankle = task.target - task.rotation @ task.point
            hip = np.array([com_xy[0], com_xy[1] + side * 0.09, pelvis_z - 0.032])
            dx, dy, dz = ankle[0] - hip[0], ankle[1] - hip[1], hip[2] - ankle[2]
            length = float(np.clip(math.sqrt(dx * dx + dy * dy + dz * dz), 0.3, thigh + shank - 1e-4))
            knee = math.pi - math.acos((thigh ** 2 + shank ** 2 - length ** 2) / (2 * thigh * shank))
            lead = math.acos((thigh ** 2 + length ** 2 - shank ** 2) / (2 * thigh * length))
            flex = math.atan2(dx, math.hypot(dz, dy)) + lead
            abd = math.atan2(side * dy, dz)
            ref[6 * leg: 6 * leg + 6] = [flex, abd, 0.0, knee, knee - flex, abd]
        return np.clip(ref, self.lower, self.upper)

    def solve(self, qpos: np.ndarray, feet: list[FootTask], com_xy: np.ndarray, pelvis_z: float,
              pelvis_rot: np.ndarray, reset_legs: tuple[int, ...] = ()) -> tuple[np.ndarray, float]:
        """Return the adjusted ``qpos`` (only root and legs change) and the largest foot residual.

        The posture prior is :meth:`leg_reference`; legs listed in ``reset_legs`` (0 left, 1 right)
        also start from it instead of from ``qpos``.
        """
        self.reference = self.leg_reference(feet, com_xy, pelvis_z)
        q = np.array(qpos, dtype=float)
        for leg in reset_legs:
            q[self.leg_qpos[6 * leg: 6 * leg + 6]] = self.reference[6 * leg: 6 * leg + 6]
        q[self.leg_qpos] = np.clip(q[self.leg_qpos], self.lower, self.upper)
        step = np.zeros(self.model.nv)
        n_root = 6
        damp = math.sqrt(self.cfg.damping) * np.eye(len(self.dofs))
        zeros = np.zeros(len(self.dofs))
        for _ in range(self.cfg.iterations):
            self._forward(q)
            r, j, _ = self._rows(feet, com_xy, pelvis_z, pelvis_rot)
            # Bounded, damped Gauss-Newton step: joint limits and a trust region are box bounds.
            legs = q[self.leg_qpos]
            lo = np.r_[np.full(n_root, -self.cfg.max_step), np.maximum(self.lower - legs, -self.cfg.max_step)]
            hi = np.r_[np.full(n_root, self.cfg.max_step), np.minimum(self.upper - legs, self.cfg.max_step)]
            hi = np.maximum(hi, lo + 1e-12)
            full = np.linalg.solve(j.T @ j + self.cfg.damping * np.eye(j.shape[1]), j.T @ r)
            if np.any(full < lo) or np.any(full > hi):
                full = lsq_linear(np.vstack([j, damp]), np.r_[r, zeros], bounds=(lo, hi), method="bvls").x
            step[:] = 0.0
            step[self.dofs] = full
            mujoco.mj_integratePos(self.model, q, step, 1.0)
            q[self.leg_qpos] = np.clip(q[self.leg_qpos], self.lower, self.upper)
            if np.abs(full).max() < self.cfg.step_tolerance:
                break
        self._forward(q)
        return q, self._rows(feet, com_xy, pelvis_z, pelvis_rot)[2]
