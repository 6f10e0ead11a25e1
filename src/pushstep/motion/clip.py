"""Reference-motion clips: the ``.npz`` format, validation, and forward kinematics on our humanoid.

A clip stores what defines a motion (root pose and hinge angles per frame, in skeleton order) plus
metadata about the push that caused it. Everything derived (link poses, velocities, CoM) is computed
on load by :func:`clip_kinematics` with ``mj_kinematics`` on the shipped MJCF, so a clip can never
disagree with the body it is played on.
"""
from __future__ import annotations

import json
import os
import zipfile
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from scipy.signal import savgol_filter
from scipy.spatial.transform import Rotation

from pushstep.body.skeleton import SITE_NAMES, load_humanoid_model, skeleton
from pushstep.io.atomic import atomic_write

FORMAT_VERSION = 1
_ARRAY_KEYS = ("fps", "root_pos", "root_quat", "joint_angles", "meta_json")


@dataclass(frozen=True)
class ClipMeta:
    """What caused a clip and where it came from. Push fields are None for clips without a push."""

    push_angle_deg: float | None = None
    """Direction of the push force in the initial heading frame, degrees counter-clockwise from
    facing: 0 pushes the body forward, 90 to its left, 180 backward."""
    force_N: float | None = None
    """Magnitude of the (constant) push force, newtons."""
    duration_s: float | None = None
    """How long the push force acts, seconds."""
    onset_s: float | None = None
    """Time of push onset from the start of the clip, seconds."""
    wall_distance_m: float | None = None
    """Distance from the initial CoM ground projection to a wall ahead (along the initial facing);
    None when there is no wall."""
    source: str = "unknown"
    """Provenance, e.g. ``synth:v1 seed=0`` or ``bvh:cmu_02_01_walk.bvh``."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Free-form JSON-serialisable details (planned steps, mapping used, ...)."""

    @property
    def impulse_Ns(self) -> float | None:
        if self.force_N is None or self.duration_s is None:
            return None
        return self.force_N * self.duration_s

    @property
    def push_interval_s(self) -> tuple[float, float] | None:
        """(onset, end) of the push in clip seconds, None when the clip records no push."""
        if self.onset_s is None or self.duration_s is None:
            return None
        return self.onset_s, self.onset_s + self.duration_s


@dataclass(frozen=True)
class Clip:
    """One motion sampled at a fixed rate; arrays are (T, ...) with T frames."""

    fps: float
    """Frames per second."""
    root_pos: np.ndarray
    """(T, 3) world position of the pelvis (the free joint), metres; z up."""
    root_quat: np.ndarray
    """(T, 4) world orientation of the pelvis, unit quaternion (w, x, y, z)."""
    joint_angles: np.ndarray
    """(T, J) hinge angles in ``skeleton().joint_names`` order, radians."""
    meta: ClipMeta = field(default_factory=ClipMeta)
    """Push and provenance metadata."""
    name: str = ""
    """Short identifier (the file stem when loaded)."""

    @property
    def n_frames(self) -> int:
        return int(self.root_pos.shape[0])

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.n_frames) / self.fps

    @property
    def qpos(self) -> np.ndarray:
        """(T, 7 + J) MuJoCo configurations of the single-agent model."""
        return np.concatenate([self.root_pos, self.root_quat, self.joint_angles], axis=1)


def validate_clip(clip: Clip, where: str = "clip") -> Clip:
    """Check shapes and values; returns the clip with float64 arrays and unit quaternions.

    Raises ValueError with a one-line message naming the first problem found.
    """
    n_joints = skeleton().dof
    fps = float(clip.fps)
    if not np.isfinite(fps) or fps <= 0:
        raise ValueError(f"{where}: fps must be a positive number, got {clip.fps!r}")
    arrays = {}
    for key, width in (("root_pos", 3), ("root_quat", 4), ("joint_angles", n_joints)):
        value = np.asarray(getattr(clip, key), dtype=float)
        if value.ndim != 2 or value.shape[1] != width:
            raise ValueError(f"{where}: {key} must have shape (T, {width}), got {value.shape}")
        if not np.all(np.isfinite(value)):
            frame = int(np.argwhere(~np.isfinite(value))[0, 0])
            raise ValueError(f"{where}: {key} has a non-finite value at frame {frame}")
        arrays[key] = value
    lengths = {k: v.shape[0] for k, v in arrays.items()}
    if len(set(lengths.values())) != 1:
        raise ValueError(f"{where}: arrays disagree on the number of frames {lengths}")
    if lengths["root_pos"] < 1:
        raise ValueError(f"{where}: clip has no frames")
    norms = np.linalg.norm(arrays["root_quat"], axis=1)
    if np.any(norms < 0.5) or np.any(norms > 1.5):
        frame = int(np.argmax((norms < 0.5) | (norms > 1.5)))
        raise ValueError(f"{where}: root_quat is not a unit quaternion at frame {frame} (norm {norms[frame]:.3g})")
    arrays["root_quat"] = arrays["root_quat"] / norms[:, None]
    return replace(clip, fps=fps, **arrays)


def save_clip(path: str | os.PathLike, clip: Clip) -> Path:
    """Validate and write ``clip`` to ``path`` (.npz, compressed, written atomically)."""
    clip = validate_clip(clip)
    meta = json.dumps({"format_version": FORMAT_VERSION, **asdict(clip.meta)})

    def write(tmp: str) -> None:
        with open(tmp, "wb") as handle:
            np.savez_compressed(handle, fps=np.float64(clip.fps), root_pos=clip.root_pos,
                                root_quat=clip.root_quat, joint_angles=clip.joint_angles,
                                meta_json=np.array(meta))

    return atomic_write(path, write, suffix=".npz")


def load_clip(path: str | os.PathLike) -> Clip:
    """Read and validate a clip; any problem is a one-line ValueError naming the file and the problem."""
    path = Path(path)
    where = path.name
    if path.exists() and not zipfile.is_zipfile(path):
        raise ValueError(f"{where}: not a readable .npz file (not a zip archive)")
    try:
        with np.load(path, allow_pickle=False) as archive:
            missing = [k for k in _ARRAY_KEYS if k not in archive.files]
            if missing:
                raise ValueError(f"{where}: not a pushstep clip, missing arrays {', '.join(missing)}")
            raw = {k: archive[k] for k in _ARRAY_KEYS}
    except FileNotFoundError:
        raise ValueError(f"{where}: no such file") from None
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise ValueError(f"{where}: not a readable .npz file ({type(exc).__name__})") from None
    if raw["fps"].shape != ():
        raise ValueError(f"{where}: fps must be a scalar, got shape {raw['fps'].shape}")
    try:
        meta_dict = json.loads(str(raw["meta_json"]))
        meta_dict.pop("format_version", None)
        meta = ClipMeta(**meta_dict)
    except (json.JSONDecodeError, TypeError) as exc:
        raise ValueError(f"{where}: bad metadata ({exc})") from None
    clip = Clip(fps=float(raw["fps"]), root_pos=raw["root_pos"], root_quat=raw["root_quat"],
                joint_angles=raw["joint_angles"], meta=meta, name=path.stem)
    return validate_clip(clip, where)


@dataclass(frozen=True)
class ClipKinematics:
    """Per-frame world-frame state of every link of a clip (T frames, B bodies, S sites)."""

    fps: float
    """Frames per second of the clip."""
    body_names: tuple[str, ...]
    """Names of the B bodies, in ``skeleton().body_names`` order (pelvis first)."""
    site_names: tuple[str, ...]
    """Names of the S sites in ``site_pos`` (``skeleton.SITE_NAMES``)."""
    pos: np.ndarray
    """(T, B, 3) body frame origins, metres."""
    quat: np.ndarray
    """(T, B, 4) body orientations (w, x, y, z), sign-continuous over time."""
    lin_vel: np.ndarray
    """(T, B, 3) smoothed finite-difference linear velocities of the body origins, m/s."""
    ang_vel: np.ndarray
    """(T, B, 3) smoothed finite-difference angular velocities in the world frame, rad/s."""
    com: np.ndarray
    """(T, 3) whole-body centre of mass, metres."""
    com_vel: np.ndarray
    """(T, 3) smoothed CoM velocity, m/s."""
    joint_vel: np.ndarray
    """(T, J) smoothed hinge velocities, rad/s."""
    site_pos: np.ndarray
    """(T, S, 3) site positions (soles, palms, shoulders, ...), metres."""


def smoothed_derivative(x: np.ndarray, fps: float, window: int = 5) -> np.ndarray:
    """Time derivative along axis 0 by a Savitzky-Golay fit (quadratic over ``window`` frames)."""
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    if n < 2:
        return np.zeros_like(x)
    if n < window or window < 3:
        return np.gradient(x, 1.0 / fps, axis=0)
    return savgol_filter(x, window, 2, deriv=1, delta=1.0 / fps, axis=0, mode="interp")


def continuous_quaternions(quat: np.ndarray) -> np.ndarray:
    """Flip signs along axis 0 so consecutive quaternions lie in the same hemisphere."""
    q = np.array(quat, dtype=float)
    if q.shape[0] < 2:
        return q
    dots = np.einsum("t...k,t...k->t...", q[1:], q[:-1])
    flips = np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=0)
    q[1:] *= flips[..., None]
    return q


def angular_velocity(quat: np.ndarray, fps: float, window: int = 5) -> np.ndarray:
    """(T, ..., 3) world-frame angular velocity from (T, ..., 4) wxyz orientations (central differences,
    then smoothed with the same Savitzky-Golay window as the linear velocities)."""
    q = np.asarray(quat, dtype=float)
    n = q.shape[0]
    lead = q.shape[1:-1]
    if n < 2:
        return np.zeros(q.shape[:-1] + (3,))
    flat = q.reshape(n, -1, 4)
    nxt = np.concatenate([flat[1:], flat[-1:]], axis=0)
    prv = np.concatenate([flat[:1], flat[:-1]], axis=0)
    span = np.full(n, 2.0)
    span[0] = span[-1] = 1.0
    rel = Rotation.from_quat(nxt.reshape(-1, 4), scalar_first=True) * \
        Rotation.from_quat(prv.reshape(-1, 4), scalar_first=True).inv()
    omega = rel.as_rotvec().reshape(n, -1, 3) * (fps / span)[:, None, None]
    if n >= window >= 3:
        omega = savgol_filter(omega, window, 2, axis=0, mode="interp")
    return omega.reshape((n,) + lead + (3,))


def clip_kinematics(clip: Clip, model: mujoco.MjModel | None = None, window: int = 5) -> ClipKinematics:
    """Forward kinematics of every frame of ``clip`` on the single-agent humanoid model."""
    model = load_humanoid_model() if model is None else model
    data = mujoco.MjData(model)
    qpos = clip.qpos
    n = qpos.shape[0]
    nb = model.nbody - 1
    site_ids = np.array([model.site(s).id for s in SITE_NAMES])
    pos = np.empty((n, nb, 3))
    quat = np.empty((n, nb, 4))
    com = np.empty((n, 3))
    sites = np.empty((n, len(site_ids), 3))
    for t in range(n):
        data.qpos[:] = qpos[t]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        pos[t] = data.xpos[1:]
        quat[t] = data.xquat[1:]
        com[t] = data.subtree_com[1]
        sites[t] = data.site_xpos[site_ids]
    quat = continuous_quaternions(quat)
    return ClipKinematics(
        fps=clip.fps,
        body_names=tuple(model.body(i).name for i in range(1, model.nbody)),
        site_names=SITE_NAMES,
        pos=pos,
        quat=quat,
        lin_vel=smoothed_derivative(pos, clip.fps, window),
        ang_vel=angular_velocity(quat, clip.fps, window),
        com=com,
        com_vel=smoothed_derivative(com, clip.fps, window),
        joint_vel=smoothed_derivative(clip.joint_angles, clip.fps, window),
        site_pos=sites,
    )


def link_states(clip: Clip, window: int = 5) -> dict[str, np.ndarray]:
    """The arrays the discriminator and the evaluation read, keyed by name (T frames, B=16 bodies):

    ``time`` (T,), ``pos`` (T, B, 3), ``quat`` (T, B, 4) wxyz, ``lin_vel`` (T, B, 3), ``ang_vel``
    (T, B, 3) world frame, ``com`` (T, 3), ``com_vel`` (T, 3), ``joint_angles`` (T, J),
    ``joint_vel`` (T, J), ``site_pos`` (T, S, 3). Body order is ``skeleton().body_names``.
    """
    kin = clip_kinematics(clip, window=window)
    return {
        "time": clip.times,
        "pos": kin.pos,
        "quat": kin.quat,
        "lin_vel": kin.lin_vel,
        "ang_vel": kin.ang_vel,
        "com": kin.com,
        "com_vel": kin.com_vel,
        "joint_angles": np.asarray(clip.joint_angles, dtype=float),
        "joint_vel": kin.joint_vel,
        "site_pos": kin.site_pos,
    }


def stance_clip(n_frames: int = 30, fps: float = 30.0) -> Clip:
    """A clip of quiet stance in the neutral pose (useful as a default and in tests)."""
    q = skeleton().neutral_qpos
    return Clip(fps=fps, root_pos=np.tile(q[:3], (n_frames, 1)), root_quat=np.tile(q[3:7], (n_frames, 1)),
                joint_angles=np.tile(q[7:], (n_frames, 1)), meta=ClipMeta(source="stance"), name="stance")
