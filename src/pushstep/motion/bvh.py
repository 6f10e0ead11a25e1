"""BVH motion capture: a small strict parser, retargeting onto our humanoid, and export of our clips.

Retargeting works on segment orientations. The BVH's axes are identified from its rest pose (up: hips
to head; left: right hip to left hip), every mapped segment's world rotation is computed per frame,
aligned with our segment by the rotation between the two rest-pose bone directions (so a T-pose arm
and our hanging arm agree), made relative to its parent segment, and decomposed into our hinge axes.
Root translation is scaled by the ratio of leg lengths (any unit works), frames are resampled, and
the body is lowered or raised per frame so the lowest sole corner touches the floor.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from pushstep.body.skeleton import SITE_NAMES, load_humanoid_model, skeleton
from pushstep.io.atomic import atomic_write
from pushstep.motion.clip import Clip, ClipMeta, validate_clip

# Our bodies that a mapping may name, parent first; the pelvis and legs are required.
SEGMENTS = ("pelvis", "lower_trunk", "upper_trunk", "head", "left_upper_arm", "left_forearm", "left_hand",
            "right_upper_arm", "right_forearm", "right_hand", "left_thigh", "left_shank", "left_foot",
            "right_thigh", "right_shank", "right_foot")
REQUIRED = ("pelvis", "left_thigh", "left_shank", "left_foot", "right_thigh", "right_shank", "right_foot")
# Segments aligned by bone direction (limbs); the others are assumed to share our rest orientation.
BONE_CHILD = {"left_upper_arm": "left_forearm", "left_forearm": "left_hand", "right_upper_arm": "right_forearm",
              "right_forearm": "right_hand", "left_thigh": "left_shank", "left_shank": "left_foot",
              "right_thigh": "right_shank", "right_shank": "right_foot"}

MAPPINGS: dict[str, dict[str, str]] = {
    "cmu": {"pelvis": "Hips", "lower_trunk": "LowerBack", "upper_trunk": "Spine1", "head": "Head",
            "left_upper_arm": "LeftArm", "left_forearm": "LeftForeArm", "left_hand": "LeftHand",
            "right_upper_arm": "RightArm", "right_forearm": "RightForeArm", "right_hand": "RightHand",
            "left_thigh": "LeftUpLeg", "left_shank": "LeftLeg", "left_foot": "LeftFoot",
            "right_thigh": "RightUpLeg", "right_shank": "RightLeg", "right_foot": "RightFoot"},
    "lafan1": {"pelvis": "Hips", "lower_trunk": "Spine", "upper_trunk": "Spine2", "head": "Head",
               "left_upper_arm": "LeftArm", "left_forearm": "LeftForeArm", "left_hand": "LeftHand",
               "right_upper_arm": "RightArm", "right_forearm": "RightForeArm", "right_hand": "RightHand",
               "left_thigh": "LeftUpLeg", "left_shank": "LeftLeg", "left_foot": "LeftFoot",
               "right_thigh": "RightUpLeg", "right_shank": "RightLeg", "right_foot": "RightFoot"},
    "generic": {"pelvis": "Hips", "lower_trunk": "Abdomen", "upper_trunk": "Chest", "head": "Head",
                "left_upper_arm": "LeftShoulder", "left_forearm": "LeftElbow", "left_hand": "LeftWrist",
                "right_upper_arm": "RightShoulder", "right_forearm": "RightElbow", "right_hand": "RightWrist",
                "left_thigh": "LeftHip", "left_shank": "LeftKnee", "left_foot": "LeftAnkle",
                "right_thigh": "RightHip", "right_shank": "RightKnee", "right_foot": "RightAnkle"},
}


@dataclass
class BvhJoint:
    name: str
    parent: int
    offset: np.ndarray
    channels: list[str]
    end_offset: np.ndarray | None = None


@dataclass
class BvhMotion:
    """A parsed BVH file: joints in file order and the raw channel values."""

    joints: list[BvhJoint]
    frame_time: float
    values: np.ndarray
    """(F, C) channel values in the order of the joints' CHANNELS lines."""
    source: str = ""

    def index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise KeyError(name)


def parse_bvh(text: str, source: str = "bvh") -> BvhMotion:
    """Parse BVH text; every problem is a one-line ValueError naming it."""
    tokens = text.split()
    pos = 0

    def take(what: str) -> str:
        nonlocal pos
        if pos >= len(tokens):
            raise ValueError(f"{source}: truncated file (expected {what} in the HIERARCHY)")
        pos += 1
        return tokens[pos - 1]

    def number(what: str) -> float:
        tok = take(what)
        try:
            value = float(tok)
        except ValueError:
            raise ValueError(f"{source}: expected a number for {what}, got {tok!r}") from None
        if not math.isfinite(value):
            raise ValueError(f"{source}: non-finite {what} ({tok})")
        return value

    if take("HIERARCHY").upper() != "HIERARCHY":
        raise ValueError(f"{source}: not a BVH file (no HIERARCHY)")
    joints: list[BvhJoint] = []
    valid_channels = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"}

    def expect(word: str, context: str) -> None:
        tok = take(word)
        if tok.upper() != word.upper():
            raise ValueError(f"{source}: expected {word!r} {context}, got {tok!r}")

    def joint(name: str, parent: int) -> None:
        expect("{", f"after joint {name}")
        expect("OFFSET", f"in joint {name}")
        offset = np.array([number(f"OFFSET of {name}") for _ in range(3)])
        expect("CHANNELS", f"in joint {name}")
        count_tok = take(f"channel count of {name}")
        if not count_tok.isdigit() or int(count_tok) > 6:
            raise ValueError(f"{source}: bad channel count {count_tok!r} for joint {name}")
        channels = [take(f"channels of {name}") for _ in range(int(count_tok))]
        bad = [c for c in channels if c not in valid_channels]
        if bad:
            raise ValueError(f"{source}: joint {name} has unknown channel {bad[0]!r} "
                             f"(does its channel count {count_tok} match the channels listed?)")
        joints.append(BvhJoint(name, parent, offset, channels))
        me = len(joints) - 1
        while True:
            tok = take(f"JOINT, End Site or '}}' in joint {name}")
            if tok.upper() == "JOINT":
                joint(take("joint name"), me)
            elif tok.upper() == "END":
                expect("Site", f"in joint {name}")
                expect("{", f"after End Site of {name}")
                expect("OFFSET", f"in End Site of {name}")
                joints[me].end_offset = np.array([number(f"End Site OFFSET of {name}") for _ in range(3)])
                expect("}", f"closing End Site of {name}")
            elif tok == "}":
                return
            else:
                raise ValueError(f"{source}: unexpected {tok!r} in joint {name} (wrong channel count?)")

    expect("ROOT", "at the start of the HIERARCHY")
    joint(take("root name"), -1)
    if take("MOTION").upper() != "MOTION":
        raise ValueError(f"{source}: expected MOTION after the HIERARCHY")
    if take("Frames:") != "Frames:":
        raise ValueError(f"{source}: expected 'Frames:'")
    n_tok = take("frame count")
    if not n_tok.isdigit():
        raise ValueError(f"{source}: bad frame count {n_tok!r}")
    n_frames = int(n_tok)
    if take("Frame") != "Frame" or take("Time:") != "Time:":
        raise ValueError(f"{source}: expected 'Frame Time:'")
    frame_time = number("Frame Time")
    if frame_time <= 0:
        raise ValueError(f"{source}: Frame Time must be positive, got {frame_time}")
    n_channels = sum(len(j.channels) for j in joints)
    lines = [ln for ln in text[text.find("Time:"):].splitlines()[1:] if ln.strip()]
    if len(lines) < n_frames:
        raise ValueError(f"{source}: truncated file, header declares {n_frames} frames but {len(lines)} are present")
    values = np.empty((n_frames, n_channels))
    for f in range(n_frames):
        row = lines[f].split()
        if len(row) != n_channels:
            raise ValueError(f"{source}: frame {f} has {len(row)} values, the hierarchy needs {n_channels}")
        try:
            values[f] = [float(v) for v in row]
        except ValueError:
            raise ValueError(f"{source}: frame {f} has a value that is not a number") from None
    if not np.all(np.isfinite(values)):
        f = int(np.argwhere(~np.isfinite(values))[0, 0])
        raise ValueError(f"{source}: frame {f} has a non-finite (NaN/inf) value")
    if n_frames < 2:
        raise ValueError(f"{source}: needs at least 2 frames, found {n_frames}")
    return BvhMotion(joints=joints, frame_time=frame_time, values=values, source=source)


def read_bvh(path: str | os.PathLike) -> BvhMotion:
    path = Path(path)
    try:
        text = path.read_text(errors="replace")
    except OSError as exc:
        raise ValueError(f"{path.name}: cannot read ({exc.strerror})") from None
    return parse_bvh(text, path.name)


def _local_transforms(motion: BvhMotion) -> tuple[np.ndarray, np.ndarray]:
    """Per joint and frame: local rotation matrices (F, J, 3, 3) and translations (F, J, 3)."""
    n = motion.values.shape[0]
    rots = np.tile(np.eye(3), (n, len(motion.joints), 1, 1))
    trans = np.tile(np.stack([j.offset for j in motion.joints]), (n, 1, 1))
    col = 0
    for ji, joint in enumerate(motion.joints):
        order, angles = "", []
        for c in joint.channels:
            v = motion.values[:, col]
            col += 1
            if c.endswith("position"):
                trans[:, ji, "XYZ".index(c[0])] += v  # position channels add to the OFFSET
            else:
                order += c[0]
                angles.append(v)
        if order:
            # BVH rotation channels compose left to right in the listed order (intrinsic).
            rots[:, ji] = Rotation.from_euler(order.upper(), np.stack(angles, axis=1), degrees=True).as_matrix()
    return rots, trans


def _global(motion: BvhMotion, rots: np.ndarray, trans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    g_rot = np.empty_like(rots)
    g_pos = np.empty_like(trans)
    for ji, joint in enumerate(motion.joints):
        if joint.parent < 0:
            g_rot[:, ji], g_pos[:, ji] = rots[:, ji], trans[:, ji]
        else:
            p = joint.parent
            g_rot[:, ji] = g_rot[:, p] @ rots[:, ji]
            g_pos[:, ji] = g_pos[:, p] + np.einsum("fij,fj->fi", g_rot[:, p], trans[:, ji])
    return g_rot, g_pos


def resolve_mapping(motion: BvhMotion, mapping: str | dict | None) -> tuple[str, dict[str, str]]:
    """Pick the named, given or best-matching mapping; missing required joints are a ValueError."""
    names = {j.name for j in motion.joints}
    if isinstance(mapping, dict):
        label, table = "custom", mapping
    elif mapping is None:
        label = max(MAPPINGS, key=lambda k: sum(v in names for v in MAPPINGS[k].values()))
        table = MAPPINGS[label]
    elif mapping in MAPPINGS:
        label, table = mapping, MAPPINGS[mapping]
    else:
        path = Path(mapping)
        if not path.exists():
            raise ValueError(f"unknown mapping {mapping!r} (use {', '.join(MAPPINGS)} or a JSON file)")
        try:
            table = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path.name}: mapping is not valid JSON ({exc.msg})") from None
        label = path.stem
    unknown = [k for k in table if k not in SEGMENTS]
    if unknown:
        raise ValueError(f"mapping {label!r} names bodies we do not have: {', '.join(unknown)}")
    missing = [table.get(s, s) for s in REQUIRED if table.get(s) not in names]
    if missing:
        raise ValueError(f"{motion.source}: missing joints required by mapping {label!r}: {', '.join(missing)}")
    return label, {k: v for k, v in table.items() if v in names}


def _decompose(local: np.ndarray, axes: list[np.ndarray], limits: np.ndarray) -> np.ndarray:
    """Angles (F, n) with local = R(a1, q1) R(a2, q2) ... for our (signed unit) hinge axes.

    A Tait-Bryan decomposition has two solutions; per frame the one that violates the joint
    ``limits`` (n, 2) least is kept (a raised arm is flex 120, not flex -60 with abduction 180).
    """
    n = len(axes)
    basis = [int(np.argmax(np.abs(a))) for a in axes]
    signs = np.array([np.sign(a[b]) for a, b in zip(axes, basis)])
    seq = "".join("XYZ"[b] for b in basis)
    seq += "".join(c for c in "XYZ" if c not in seq)[: 3 - n]
    first = Rotation.from_matrix(local).as_euler(seq)
    second = np.stack([first[:, 0] + np.pi, np.pi - first[:, 1], first[:, 2] + np.pi], axis=1)
    second = (second + np.pi) % (2 * np.pi) - np.pi
    best = []
    for cand in (first, second):
        # Our joint cannot make the rotation about an axis it lacks, so that angle must be ~0.
        ours = cand[:, :n] * signs
        excess = np.maximum(limits[:, 0] - ours, 0) + np.maximum(ours - limits[:, 1], 0)
        best.append((ours, excess.sum(axis=1) + np.abs(cand[:, n:]).sum(axis=1)))
    pick = best[1][1] < best[0][1] - 1e-9
    return np.where(pick[:, None], best[1][0], best[0][0])


def _drop_rest_frames(motion: BvhMotion) -> BvhMotion:
    """Drop leading calibration frames whose rotation channels are all zero (CMU's T-pose frame)."""
    rot_cols = [i for i, c in enumerate(c for j in motion.joints for c in j.channels) if c.endswith("rotation")]
    still = np.all(np.abs(motion.values[:, rot_cols]) < 1e-9, axis=1)
    first = int(np.argmin(still)) if not still.all() else 0
    if first == 0 or motion.values.shape[0] - first < 2:
        return motion
    return BvhMotion(motion.joints, motion.frame_time, motion.values[first:], motion.source)


def import_bvh(path: str | os.PathLike, mapping: str | dict | None = None, fps: float = 30.0) -> Clip:
    """Read a BVH file and retarget it onto our humanoid at ``fps``."""
    motion = read_bvh(path)
    return retarget(motion, mapping, fps)


def retarget(motion: BvhMotion, mapping: str | dict | None = None, fps: float = 30.0) -> Clip:
    label, table = resolve_mapping(motion, mapping)
    motion = _drop_rest_frames(motion)
    model = load_humanoid_model()
    sk = skeleton()
    rots, trans = _local_transforms(motion)
    g_rot, g_pos = _global(motion, rots, trans)
    zero = np.zeros_like(motion.values[:1])
    rest_motion = BvhMotion(motion.joints, motion.frame_time, zero)
    rest_pos = _global(rest_motion, *_local_transforms(rest_motion))[1][0]
    jid = {seg: motion.index(name) for seg, name in table.items()}
    # BVH axes from the rest pose: up = hips -> head (or -> legs reversed), left = right hip -> left hip.
    pelvis = rest_pos[jid["pelvis"]]
    if "head" in jid:
        up = rest_pos[jid["head"]] - pelvis
    else:
        up = pelvis - 0.5 * (rest_pos[jid["left_foot"]] + rest_pos[jid["right_foot"]])
    left = rest_pos[jid["left_thigh"]] - rest_pos[jid["right_thigh"]]
    if np.linalg.norm(left) < 1e-9:
        left = rest_pos[jid["left_shank"]] - rest_pos[jid["right_shank"]]
    up = up / np.linalg.norm(up)
    left = left - up * (left @ up)
    left = left / np.linalg.norm(left)
    fwd = np.cross(left, up)
    conv = np.stack([fwd, left, up])  # rows: our x, y, z in BVH coordinates
    world = np.einsum("ij,fkjl,ml->fkim", conv, g_rot, conv)  # C G C^T
    pos = np.einsum("ij,fkj->fki", conv, g_pos)
    rest_ours = np.einsum("ij,kj->ki", conv, rest_pos)
    # Our rest bone directions from the model (qpos = 0).
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    body_pos = {s: data.xpos[model.body(s).id].copy() for s in SEGMENTS}
    align = {seg: np.eye(3) for seg in SEGMENTS}
    for seg, child in BONE_CHILD.items():
        if seg in jid and child in jid:
            ours = body_pos[child] - body_pos[seg]
            theirs = rest_ours[jid[child]] - rest_ours[jid[seg]]
            if np.linalg.norm(theirs) > 1e-9:
                rot, _ = Rotation.align_vectors([theirs], [ours])
                align[seg] = rot.as_matrix()
                if child in ("left_hand", "right_hand"):
                    align[child] = align[seg]
    seg_world = {s: world[:, jid[s]] @ align[s] for s in jid}
    parent_of = {"lower_trunk": "pelvis", "upper_trunk": "lower_trunk", "head": "upper_trunk",
                 "left_upper_arm": "upper_trunk", "right_upper_arm": "upper_trunk", "left_forearm": "left_upper_arm",
                 "right_forearm": "right_upper_arm", "left_hand": "left_forearm", "right_hand": "right_forearm",
                 "left_thigh": "pelvis", "right_thigh": "pelvis", "left_shank": "left_thigh",
                 "right_shank": "right_thigh", "left_foot": "left_shank", "right_foot": "right_shank"}
    n = motion.values.shape[0]
    angles = np.tile(np.zeros(sk.dof), (n, 1))
    # Segments without a mapped joint follow their parent (identity local rotation).
    for seg in SEGMENTS[1:]:
        if seg not in seg_world:
            seg_world[seg] = seg_world[parent_of[seg]]
    for seg in SEGMENTS[1:]:
        body = model.body(seg)
        jnts = [j for j in range(model.njnt) if model.jnt_bodyid[j] == body.id]
        if not jnts:
            continue
        local = np.einsum("fji,fjk->fik", seg_world[parent_of[seg]], seg_world[seg])
        vals = _decompose(local, [model.jnt_axis[j] for j in jnts], model.jnt_range[jnts])
        for k, j in enumerate(jnts):
            angles[:, sk.joint_index(model.joint(j).name)] = vals[:, k]
    angles = np.clip(angles, sk.joint_range[:, 0], sk.joint_range[:, 1])
    root_quat = Rotation.from_matrix(seg_world["pelvis"]).as_quat(scalar_first=True)
    # Scale: leg length (hip to ankle) ratio, any unit.
    theirs_leg = np.linalg.norm(rest_ours[jid["left_shank"]] - rest_ours[jid["left_thigh"]]) + \
        np.linalg.norm(rest_ours[jid["left_foot"]] - rest_ours[jid["left_shank"]])
    ours_leg = np.linalg.norm(body_pos["left_shank"] - body_pos["left_thigh"]) + \
        np.linalg.norm(body_pos["left_foot"] - body_pos["left_shank"])
    scale = ours_leg / theirs_leg
    root_pos = pos[:, jid["pelvis"]] * scale
    root_pos[:, :2] -= root_pos[0, :2]
    src_fps = 1.0 / motion.frame_time
    t_src = np.arange(n) / src_fps
    t_out = np.minimum(np.arange(int(math.floor(t_src[-1] * fps + 1e-3)) + 1) / fps, t_src[-1])
    root_pos = np.stack([np.interp(t_out, t_src, root_pos[:, i]) for i in range(3)], axis=1)
    angles = np.stack([np.interp(t_out, t_src, np.unwrap(angles[:, i])) for i in range(sk.dof)], axis=1)
    angles = np.clip(angles, sk.joint_range[:, 0], sk.joint_range[:, 1])
    root_quat = Slerp(t_src, Rotation.from_quat(root_quat, scalar_first=True))(t_out).as_quat(scalar_first=True)
    root_pos = _ground_feet(model, root_pos, root_quat, angles)
    meta = ClipMeta(source=f"bvh:{motion.source}",
                    extra={"mapping": label, "scale": float(scale), "source_fps": src_fps})
    clip = Clip(fps=fps, root_pos=root_pos, root_quat=root_quat, joint_angles=angles, meta=meta,
                name=Path(motion.source).stem)
    return validate_clip(clip, motion.source)


def _ground_feet(model: mujoco.MjModel, root_pos: np.ndarray, root_quat: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Shift each frame vertically so the lowest sole corner is on the floor."""
    data = mujoco.MjData(model)
    soles = [model.site(s).id for s in SITE_NAMES if "_sole_" in s]
    out = root_pos.copy()
    for t in range(len(out)):
        data.qpos[:3], data.qpos[3:7], data.qpos[7:] = out[t], root_quat[t], angles[t]
        mujoco.mj_kinematics(model, data)
        out[t, 2] -= data.site_xpos[soles, 2].min()
    return out


def export_bvh(clip: Clip, path: str | os.PathLike, mapping: str = "lafan1", order: str = "ZXY",
               unit_scale: float = 100.0, y_up: bool = True, fps: float | None = None) -> Path:
    """Write ``clip`` as BVH on our skeleton's rest pose (names from ``mapping``; cm and Y-up by default)."""
    model = load_humanoid_model()
    names = MAPPINGS[mapping]
    # Our frame (x fwd, y left, z up) to BVH: Y-up with Z forward and X left.
    conv = np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]], dtype=float) if y_up else np.eye(3)
    ids = {s: model.body(s).id for s in SEGMENTS}
    children = {s: [c for c in SEGMENTS if model.body_parentid[ids[c]] == ids[s]] for s in SEGMENTS}
    data = mujoco.MjData(model)
    lines = ["HIERARCHY"]

    def write(seg: str, depth: int) -> None:
        pad = "\t" * depth
        off = conv @ model.body_pos[ids[seg]] * unit_scale if seg != "pelvis" else np.zeros(3)
        head = "ROOT" if seg == "pelvis" else "JOINT"
        lines.append(f"{pad}{head} {names[seg]}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}\tOFFSET {off[0]:.5f} {off[1]:.5f} {off[2]:.5f}")
        chans = " ".join(f"{c}rotation" for c in order)
        if seg == "pelvis":
            lines.append(f"{pad}\tCHANNELS 6 Xposition Yposition Zposition {chans}")
        else:
            lines.append(f"{pad}\tCHANNELS 3 {chans}")
        for c in children[seg]:
            write(c, depth + 1)
        if not children[seg]:
            lines.append(f"{pad}\tEnd Site\n{pad}\t{{\n{pad}\t\tOFFSET 0 {-0.1 * unit_scale:.5f} 0\n{pad}\t}}")
        lines.append(f"{pad}}}")

    write("pelvis", 0)
    qpos = clip.qpos
    if fps is not None and fps != clip.fps:
        t_src = clip.times
        t_out = np.minimum(np.arange(int(math.floor(t_src[-1] * fps + 1e-3)) + 1) / fps, t_src[-1])
        rq = Slerp(t_src, Rotation.from_quat(clip.root_quat, scalar_first=True))(t_out).as_quat(scalar_first=True)
        other = np.stack([np.interp(t_out, t_src, qpos[:, i]) for i in range(qpos.shape[1])], axis=1)
        other[:, 3:7] = rq
        qpos = other
    rate = clip.fps if fps is None else fps
    lines += ["MOTION", f"Frames: {len(qpos)}", f"Frame Time: {1.0 / rate:.7f}"]
    order_seq = order.upper()
    for q in qpos:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        row = list(conv @ data.xpos[ids["pelvis"]] * unit_scale)
        for seg in _dfs(children):
            rot = data.xmat[ids[seg]].reshape(3, 3)
            if seg != "pelvis":
                rot = data.xmat[model.body_parentid[ids[seg]]].reshape(3, 3).T @ rot
            rot = conv @ rot @ conv.T
            row += list(Rotation.from_matrix(rot).as_euler(order_seq, degrees=True))
        lines.append(" ".join(f"{v:.6f}" for v in row))
    text = "\n".join(lines) + "\n"

    def out(tmp: str) -> None:
        Path(tmp).write_text(text)

    return atomic_write(path, out, suffix=".bvh")


def _dfs(children: dict[str, list[str]], seg: str = "pelvis") -> list[str]:
    out = [seg]
    for c in children[seg]:
        out += _dfs(children, c)
    return out
