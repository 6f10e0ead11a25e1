"""Looking at clips: a floor (and the clip's wall) added to our humanoid with MjSpec, frames rendered
offscreen, written as MP4 (FrameRecorder) or as a PNG strip."""
from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from pushstep.body.skeleton import HUMANOID_XML  # noqa: E402
from pushstep.io.atomic import atomic_write  # noqa: E402
from pushstep.motion.clip import Clip  # noqa: E402


def clip_scene(clip: Clip, wall: bool = True) -> mujoco.MjModel:
    """Our humanoid plus a floor, a light and, when the clip has one and ``wall``, its wall."""
    spec = mujoco.MjSpec.from_file(str(HUMANOID_XML))
    world = spec.worldbody
    world.add_light(pos=[0, 0, 4], dir=[0, 0, -1], diffuse=[0.8, 0.8, 0.8])
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[6, 6, 0.1], rgba=[0.55, 0.6, 0.65, 1])
    wall_x = clip.meta.extra.get("wall_x")
    if wall and clip.meta.wall_distance_m is not None:
        if wall_x is None:
            wall_x = float(clip.root_pos[0, 0] + clip.meta.wall_distance_m)
        world.add_geom(name="wall", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[wall_x + 0.05, 0, 1.1],
                       size=[0.05, 1.5, 1.1], rgba=[0.8, 0.78, 0.7, 0.6])
    return spec.compile()


def _frames(clip: Clip, model: mujoco.MjModel, indices, width: int, height: int,
            azimuth: float, distance: float) -> list[np.ndarray]:
    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, height=height, width=width)
    camera = mujoco.MjvCamera()
    camera.distance, camera.azimuth, camera.elevation = distance, azimuth, -12.0
    qpos = clip.qpos
    centre = qpos[:, :2].mean(axis=0)
    out = []
    try:
        for k in indices:
            data.qpos[: qpos.shape[1]] = qpos[k]
            mujoco.mj_forward(model, data)
            camera.lookat[:] = [centre[0], centre[1], 0.9]
            renderer.update_scene(data, camera=camera)
            out.append(renderer.render().copy())
    finally:
        renderer.close()
    return out


def render_clip(clip: Clip, out: str | os.PathLike, width: int = 480, height: int = 360, wall: bool = True,
                azimuth: float = 120.0, distance: float = 3.6) -> Path:
    """Write the clip as an MP4 at its own frame rate."""
    from pushstep.io.video import FrameRecorder

    model = clip_scene(clip, wall)
    recorder = FrameRecorder(model, width=width, height=height, distance=distance, azimuth=azimuth,
                             elevation=-12.0, lookat=[*clip.root_pos[:, :2].mean(axis=0), 0.9])
    data = mujoco.MjData(model)
    try:
        for q in clip.qpos:
            data.qpos[: len(q)] = q
            mujoco.mj_forward(model, data)
            recorder.capture(data)
        return recorder.save(out, fps=clip.fps)
    finally:
        recorder.close()


def render_strip(clip: Clip, out: str | os.PathLike, times_s, width: int = 240, height: int = 320,
                 wall: bool = True, azimuth: float = 90.0, distance: float = 3.6) -> Path:
    """A PNG of frames at ``times_s`` side by side (side view by default)."""
    import imageio.v2 as imageio

    model = clip_scene(clip, wall)
    idx = [min(clip.n_frames - 1, int(round(t * clip.fps))) for t in times_s]
    strip = np.concatenate(_frames(clip, model, idx, width, height, azimuth, distance), axis=1)
    return atomic_write(out, lambda tmp: imageio.imwrite(tmp, strip, format="png"), suffix=".png")
