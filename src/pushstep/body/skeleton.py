"""The pushstep humanoid's skeleton: names, joint limits, sites, neutral pose and action scaling.

Everything here is read from the single-agent MJCF (``humanoid.xml``) so that the XML stays the one
source of truth. Other modules address an agent's joints and bodies by the names defined here.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

HUMANOID_XML: Path = Path(str(resources.files("pushstep.body") / "humanoid.xml"))

SITE_NAMES = (
    "push_back", "left_shoulder", "right_shoulder", "left_palm", "right_palm", "head_top", "pelvis",
    "left_sole_heel_in", "left_sole_heel_out", "left_sole_toe_in", "left_sole_toe_out",
    "right_sole_heel_in", "right_sole_heel_out", "right_sole_toe_in", "right_sole_toe_out",
)
FOOT_BODIES = ("left_foot", "right_foot")
HAND_BODIES = ("left_hand", "right_hand")

# Quiet-stance pose (radians) for joints that are not zero. The slight ankle dorsiflexion leans the
# body forward so the CoM projects ~4 cm in front of the ankle, over mid-foot, as in human stance.
NEUTRAL_JOINT_ANGLES: dict[str, float] = {
    "left_ankle_dorsi": np.deg2rad(2.5), "right_ankle_dorsi": np.deg2rad(2.5),
    "left_knee_flex": np.deg2rad(3.0), "right_knee_flex": np.deg2rad(3.0),
    "left_hip_flex": np.deg2rad(0.5), "right_hip_flex": np.deg2rad(0.5),
    "left_shoulder_abd": np.deg2rad(6.0), "right_shoulder_abd": np.deg2rad(6.0),
    "left_elbow_flex": np.deg2rad(8.0), "right_elbow_flex": np.deg2rad(8.0),
}


@dataclass(frozen=True)
class Skeleton:
    """Static description of one humanoid, in the order the single-agent model defines."""

    body_names: tuple[str, ...]
    """Bodies of the humanoid (world excluded), root first."""
    joint_names: tuple[str, ...]
    """Hinge joints in qpos order (the free root joint excluded); actuators follow the same order."""
    joint_range: np.ndarray
    """(J, 2) lower and upper limit of each hinge, radians."""
    kp: np.ndarray
    """(J,) PD proportional gain of each servo, N m / rad."""
    kd: np.ndarray
    """(J,) PD derivative gain of each servo, N m s / rad."""
    torque_limit: np.ndarray
    """(J,) maximum servo torque, N m."""
    body_mass: np.ndarray
    """(B,) mass of each body, kg."""
    neutral_qpos: np.ndarray
    """(7 + J,) quiet-stance configuration: root position, root quaternion (w, x, y, z), joint angles."""

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    @property
    def mass(self) -> float:
        return float(self.body_mass.sum())

    def joint_index(self, name: str) -> int:
        return self.joint_names.index(name)

    def body_index(self, name: str) -> int:
        return self.body_names.index(name)

    @property
    def action_offset(self) -> np.ndarray:
        """Middle of each joint range: the PD target for a zero action."""
        return self.joint_range.mean(axis=1)

    @property
    def action_scale(self) -> np.ndarray:
        """Half-width of each joint range, so that actions in [-1, 1] span the range."""
        return 0.5 * (self.joint_range[:, 1] - self.joint_range[:, 0])

    def targets_from_actions(self, actions: np.ndarray) -> np.ndarray:
        """PD targets (radians) from normalised actions in [-1, 1]; works on any leading shape."""
        return self.action_offset + np.clip(actions, -1.0, 1.0) * self.action_scale

    def actions_from_targets(self, targets: np.ndarray) -> np.ndarray:
        return (targets - self.action_offset) / self.action_scale


def load_humanoid_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(HUMANOID_XML))


@lru_cache(maxsize=1)
def skeleton() -> Skeleton:
    """The skeleton of the shipped humanoid (cached; treat the arrays as read-only)."""
    model = load_humanoid_model()
    body_names = tuple(model.body(i).name for i in range(1, model.nbody))
    hinge_ids = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    joint_names = tuple(model.joint(j).name for j in hinge_ids)
    actuated = [model.joint(model.actuator_trnid[a, 0]).name for a in range(model.nu)]
    if tuple(actuated) != joint_names:
        raise ValueError("humanoid.xml: actuators must follow the joint order")
    neutral = model.qpos0.copy()
    for name, angle in NEUTRAL_JOINT_ANGLES.items():
        neutral[model.jnt_qposadr[model.joint(name).id]] = angle
    # Put the soles on the floor in the neutral pose.
    data = mujoco.MjData(model)
    data.qpos[:] = neutral
    mujoco.mj_kinematics(model, data)
    sole_ids = [model.site(n).id for n in SITE_NAMES if "_sole_" in n]
    neutral[2] -= data.site_xpos[sole_ids, 2].min()
    return Skeleton(
        body_names=body_names,
        joint_names=joint_names,
        joint_range=model.jnt_range[hinge_ids].copy(),
        kp=model.actuator_gainprm[:, 0].copy(),
        kd=-model.actuator_biasprm[:, 2].copy(),
        torque_limit=model.actuator_forcerange[:, 1].copy(),
        body_mass=model.body_mass[1:].copy(),
        neutral_qpos=neutral,
    )
