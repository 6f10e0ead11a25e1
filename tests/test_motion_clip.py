"""Clip format: save/load round trip, validation errors, forward kinematics and velocities."""
from __future__ import annotations

import numpy as np
import pytest

from pushstep.body.skeleton import skeleton
from pushstep.motion.clip import (Clip, ClipMeta, angular_velocity, clip_kinematics, link_states,
                                  load_clip, save_clip, stance_clip)


def _moving_clip(n: int = 40, fps: float = 30.0, speed: float = 0.5, yaw_rate: float = 0.8) -> Clip:
    base = stance_clip(n, fps)
    t = np.arange(n) / fps
    pos = base.root_pos.copy()
    pos[:, 0] += speed * t
    half = 0.5 * yaw_rate * t
    quat = np.stack([np.cos(half), 0 * t, 0 * t, np.sin(half)], axis=1)
    meta = ClipMeta(push_angle_deg=45.0, force_N=110.0, duration_s=0.2, onset_s=0.5, wall_distance_m=1.0,
                    source="test", extra={"k": [1, 2]})
    return Clip(fps=fps, root_pos=pos, root_quat=quat, joint_angles=base.joint_angles, meta=meta, name="moving")


def test_round_trip(tmp_path):
    clip = _moving_clip()
    path = save_clip(tmp_path / "c.npz", clip)
    back = load_clip(path)
    assert back.name == "c" and back.fps == 30.0
    np.testing.assert_allclose(back.qpos, clip.qpos)
    assert back.meta == clip.meta
    assert back.meta.impulse_Ns == pytest.approx(22.0)


def _write_raw(path, **arrays):
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize("change, words", [
    (dict(root_pos=np.zeros((10, 2))), "root_pos must have shape"),
    (dict(joint_angles=np.zeros((10, 5))), "joint_angles must have shape"),
    (dict(root_quat=np.zeros((10, 4))), "not a unit quaternion"),
    (dict(fps=np.float64(-3)), "fps must be a positive"),
    (dict(root_pos=np.zeros((9, 3))), "disagree on the number of frames"),
])
def test_bad_arrays_are_one_line_value_errors(tmp_path, change, words):
    q = skeleton().neutral_qpos
    arrays = dict(fps=np.float64(30), root_pos=np.tile(q[:3], (10, 1)), root_quat=np.tile(q[3:7], (10, 1)),
                  joint_angles=np.tile(q[7:], (10, 1)), meta_json=np.array("{}"))
    arrays.update(change)
    with pytest.raises(ValueError, match=words) as info:
        load_clip(_write_raw(tmp_path / "bad.npz", **arrays))
    assert "\n" not in str(info.value) and "bad.npz" in str(info.value)


def test_nan_missing_and_garbage(tmp_path):
    q = skeleton().neutral_qpos
    angles = np.tile(q[7:], (10, 1))
    angles[4, 3] = np.nan
    base = dict(fps=np.float64(30), root_pos=np.tile(q[:3], (10, 1)), root_quat=np.tile(q[3:7], (10, 1)),
                meta_json=np.array("{}"))
    with pytest.raises(ValueError, match="non-finite value at frame 4"):
        load_clip(_write_raw(tmp_path / "nan.npz", joint_angles=angles, **base))
    with pytest.raises(ValueError, match="missing arrays joint_angles"):
        load_clip(_write_raw(tmp_path / "missing.npz", **base))
    (tmp_path / "junk.npz").write_bytes(b"not a zip at all")
    with pytest.raises(ValueError, match="not a readable .npz"):
        load_clip(tmp_path / "junk.npz")
    with pytest.raises(ValueError, match="no such file"):
        load_clip(tmp_path / "absent.npz")


def test_link_states_shapes_and_velocities():
    clip = _moving_clip()
    states = link_states(clip)
    n, b = clip.n_frames, len(skeleton().body_names)
    assert states["pos"].shape == (n, b, 3) and states["quat"].shape == (n, b, 4)
    assert states["lin_vel"].shape == (n, b, 3) and states["ang_vel"].shape == (n, b, 3)
    assert states["com"].shape == (n, 3) and states["joint_vel"].shape == (n, skeleton().dof)
    # Rigid motion: every link rotates at the yaw rate, the pelvis translates at the root speed.
    np.testing.assert_allclose(states["ang_vel"][:, :, 2], 0.8, atol=1e-6)
    np.testing.assert_allclose(states["lin_vel"][:, 0, 0], 0.5, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(states["quat"], axis=-1), 1.0, atol=1e-9)
    # The CoM of the neutral pose sits over the feet at about 0.96 m.
    assert 0.9 < states["com"][0, 2] < 1.0


def test_quaternion_sign_flips_do_not_spike_angular_velocity():
    clip = _moving_clip(yaw_rate=0.0)
    quat = clip.root_quat.copy()
    quat[::2] *= -1  # same orientations, alternating signs
    omega = angular_velocity(quat[:, None, :], 30.0)
    assert np.abs(omega).max() < 1e-9
    kin = clip_kinematics(Clip(fps=30.0, root_pos=clip.root_pos, root_quat=quat, joint_angles=clip.joint_angles))
    assert np.abs(kin.ang_vel).max() < 1e-9
