"""Figures of the generated dataset: CoM displacement and velocity along the push for several force
levels (the shape of the paper's Figure 4 references), and a frame strip of one clip.

``python -m pushstep.motion.figures --out out/motions`` writes both from the shipped dataset.
"""
from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

import numpy as np

from pushstep.io.atomic import atomic_write
from pushstep.motion.clip import Clip, clip_kinematics, load_clip
from pushstep.motion.synth import clip_name, shipped_dataset_dir


def com_figure(clips: list[Clip], out: str | os.PathLike, title: str = "") -> Path:
    """CoM displacement (left) and velocity (right) along the push direction, time from push onset."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_x, ax_v) = plt.subplots(1, 2, figsize=(9, 3.4))
    for clip in clips:
        kin = clip_kinematics(clip)
        a = math.radians(clip.meta.push_angle_deg or 0.0)
        d = np.array([math.cos(a), math.sin(a)])
        t = clip.times - (clip.meta.onset_s or 0.0)
        x = (kin.com[:, :2] - kin.com[0, :2]) @ d
        v = kin.com_vel[:, :2] @ d
        label = f"{clip.meta.force_N:.0f} N ({clip.meta.impulse_Ns:.0f} N s)"
        line, = ax_x.plot(t, x, label=label)
        ax_v.plot(t, v, color=line.get_color())
        for step in clip.meta.extra.get("steps", []):
            if step["kind"] == "recovery":
                k = min(clip.n_frames - 1, int(round(step["t_land"] * clip.fps)))
                ax_x.plot(t[k], x[k], "o", color=line.get_color(), ms=4)
    ax_x.set(xlabel="time since push onset [s]", ylabel="CoM displacement along push [m]")
    ax_v.set(xlabel="time since push onset [s]", ylabel="CoM velocity along push [m/s]")
    for ax in (ax_x, ax_v):
        ax.axvspan(0.0, clips[0].meta.duration_s or 0.0, color="0.9")
        ax.grid(alpha=0.3)
    ax_x.legend(fontsize=8, title="dots: step touchdown", title_fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()

    def write(tmp: str) -> None:
        fig.savefig(tmp, dpi=130, format="png")

    path = atomic_write(out, write, suffix=".png")
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    from pushstep.motion.render import render_strip

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/motions"))
    parser.add_argument("--dir", type=Path, default=None, help="dataset directory (default: shipped)")
    args = parser.parse_args(argv)
    root = shipped_dataset_dir() if args.dir is None else args.dir
    forces = (70, 110, 150, 200)
    for angle, wall in ((180, False), (0, True), (90, False)):
        clips = [load_clip(root / f"{clip_name(angle, f, wall)}.npz") for f in forces]
        com_figure(clips, args.out / f"com_angle{angle:03d}_{'wall' if wall else 'open'}.png",
                   f"push {angle} deg ({'wall 1 m ahead' if wall else 'no wall'}), 0.2 s")
    clip = load_clip(root / f"{clip_name(0, 200, True)}.npz")
    onset = clip.meta.onset_s
    times = [onset - 0.2, onset + 0.15, onset + 0.35, onset + 0.55, onset + 0.8, onset + 1.1, onset + 1.6,
             clip.n_frames / clip.fps - 0.05]
    render_strip(clip, args.out / "strip_push_a000_f200_wall.png", times, width=220, height=330)
    print(f"wrote figures to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
