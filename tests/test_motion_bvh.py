"""BVH import: the real CMU walk, a round trip through our own export, and bad files."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pushstep.body.skeleton import skeleton
from pushstep.motion.bvh import export_bvh, import_bvh, parse_bvh
from pushstep.motion.clip import ClipMeta, Clip, clip_kinematics, stance_clip
from pushstep.motion.cli import main

CMU = Path("/work/shared/mocap/cmu_02_01_walk.bvh")


def _posed_clip() -> Clip:
    """Two seconds of a smooth, fairly large motion over many joints (inside the limits)."""
    sk = skeleton()
    base = stance_clip(60, 30.0)
    t = base.times[:, None]
    lo, hi = sk.joint_range[:, 0], sk.joint_range[:, 1]
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    phase = np.arange(sk.dof)[None, :] * 0.7
    angles = mid + 0.4 * half * np.sin(2.0 * t + phase)
    pos = base.root_pos.copy()
    pos[:, 0] += 0.4 * base.times
    yaw = 0.3 * np.sin(base.times)
    quat = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], axis=1)
    return Clip(fps=30.0, root_pos=pos, root_quat=quat, joint_angles=angles, meta=ClipMeta(source="test"))


@pytest.mark.skipif(not CMU.exists(), reason="shared CMU file not present")
def test_cmu_walk_imports_as_plausible_walking():
    clip = import_bvh(CMU)
    assert clip.fps == 30.0 and clip.meta.extra["mapping"] == "cmu"
    assert 80 <= clip.n_frames <= 90  # 344 frames at 120 fps
    assert np.all(np.isfinite(clip.qpos))
    kin = clip_kinematics(clip)
    sk = skeleton()
    lf, rf = kin.pos[:, sk.body_index("left_foot")], kin.pos[:, sk.body_index("right_foot")]
    lead = np.sign(lf[5:, 0] - rf[5:, 0])
    assert np.count_nonzero(np.diff(lead[lead != 0])) >= 3  # the feet alternate
    travel = clip.root_pos[-1, :2] - clip.root_pos[5, :2]
    assert 2.0 < np.linalg.norm(travel) < 5.0  # ~1.2 m/s for 2.8 s
    knee = np.degrees(clip.joint_angles[5:, sk.joint_index("left_knee_flex")])
    assert knee.max() > 40
    soles = kin.site_pos[:, [i for i, n in enumerate(kin.site_names) if "_sole_" in n], 2]
    assert soles.min() > -1e-6 and np.all(soles.min(axis=1) < 1e-6)  # grounded every frame


@pytest.mark.parametrize("order, unit, fps", [("ZXY", 100.0, 60.0), ("XYZ", 1 / 0.0254, 30.0), ("ZYX", 1.0, 120.0)])
def test_export_then_import_recovers_the_angles(tmp_path, order, unit, fps):
    clip = _posed_clip()
    path = export_bvh(clip, tmp_path / "ours.bvh", mapping="lafan1", order=order, unit_scale=unit, fps=fps)
    back = import_bvh(path)
    assert back.meta.extra["mapping"] == "lafan1" and back.n_frames == clip.n_frames
    err = np.degrees(np.abs(back.joint_angles - clip.joint_angles))
    assert err.max() < 3.0, skeleton().joint_names[int(err.max(axis=0).argmax())]
    np.testing.assert_allclose(back.root_pos[:, :2] - back.root_pos[0, :2], clip.root_pos[:, :2] - clip.root_pos[0, :2],
                               atol=0.02)


def _good_text(tmp_path) -> str:
    return export_bvh(stance_clip(5), tmp_path / "s.bvh").read_text()


def _variants(text: str) -> dict[str, tuple[str, str]]:
    lines = text.splitlines()
    motion = lines.index("MOTION")
    short_row = lines[:]
    short_row[motion + 3] = " ".join(short_row[motion + 3].split()[:-1])
    nan_row = lines[:]
    vals = nan_row[motion + 4].split()
    vals[7] = "nan"
    nan_row[motion + 4] = " ".join(vals)
    bad_count = text.replace("CHANNELS 3 Zrotation", "CHANNELS 2 Zrotation", 1)
    return {
        "missing joint": (text.replace("LeftUpLeg", "LeftThigh"), "missing joints required by mapping"),
        "channel count": (bad_count, "channel"),
        "short frame": ("\n".join(short_row), "frame 0 has"),
        "nan": ("\n".join(nan_row), "non-finite"),
        "truncated motion": ("\n".join(lines[:motion + 5]), "truncated file"),
        "truncated hierarchy": ("\n".join(lines[:20]), "truncated file"),
        "not bvh": ("hello world", "not a BVH file"),
    }


@pytest.mark.parametrize("case", ["missing joint", "channel count", "short frame", "nan", "truncated motion",
                                  "truncated hierarchy", "not bvh"])
def test_bad_bvh_gives_one_line_error_and_exit_2(tmp_path, capsys, case):
    text, words = _variants(_good_text(tmp_path))[case]
    bad = tmp_path / "bad.bvh"
    bad.write_text(text)
    with pytest.raises(ValueError, match=words):
        import_bvh(bad)
    assert main(["motions", "import", str(bad), "--out", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pushstep: error:") and "\n" not in err and "Traceback" not in err


def test_tabs_cm_and_other_names(tmp_path):
    text = _good_text(tmp_path)
    names = {"Hips": "Hips", "Spine2": "Chest", "Spine": "Abdomen", "LeftUpLeg": "LeftHip", "LeftLeg": "LeftKnee",
             "LeftFoot": "LeftAnkle", "RightUpLeg": "RightHip", "RightLeg": "RightKnee", "RightFoot": "RightAnkle",
             "LeftArm": "LeftShoulder", "LeftForeArm": "LeftElbow", "LeftHand": "LeftWrist",
             "RightArm": "RightShoulder", "RightForeArm": "RightElbow", "RightHand": "RightWrist"}
    for old, new in names.items():
        text = text.replace(f"JOINT {old}\n", f"JOINT {new}\n")
    path = tmp_path / "generic.bvh"
    path.write_text(text.replace(" ", "\t"))
    clip = import_bvh(path)
    assert clip.meta.extra["mapping"] == "generic"
    assert parse_bvh(text).joints[0].name == "Hips"
