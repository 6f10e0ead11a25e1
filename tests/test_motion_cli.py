"""The `motions` command group end to end (small grids so it stays fast)."""
from __future__ import annotations

import argparse
import json

import pytest

from pushstep.motion.cli import add_motions_parser, main
from pushstep.motion.synth import shipped_dataset_dir


def test_registers_on_a_parent_parser():
    parser = argparse.ArgumentParser(prog="pushstep")
    add_motions_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["motions", "check", "somewhere", "--json", "f.json"])
    assert callable(args.func) and str(args.dir) == "somewhere"


def test_build_check_render(tmp_path, capsys):
    out = tmp_path / "ds"
    assert main(["motions", "build", "--out", str(out), "--angles", "180", "--forces", "150",
                 "--durations", "0.2", "1.3", "--walls", "wall", "--turns", "--quiet"]) == 0
    clips = sorted(out.glob("*.npz"))
    assert [p.name for p in clips] == ["push_a180_f150_wall.npz"]
    index = json.loads((out / "index.json").read_text())
    assert index["clips"][0]["force_N"] == 150
    # 150 N for 1.3 s backwards is more than the planner's steps can stop: listed, not written
    assert index["uncaptured"] == [{"push_angle_deg": 180.0, "force_N": 150.0, "duration_s": 1.3, "wall": True}]
    report_path = tmp_path / "check.json"
    assert main(["motions", "check", str(out), "--json", str(report_path)]) == 0
    report = json.loads(report_path.read_text())
    for key in ("max_foot_penetration_m", "max_stance_foot_sliding_m", "joint_limit_violations",
                "step_length_vs_impulse", "xcom_margin_m", "clips", "angles", "forces_N"):
        assert key in report
    assert report["clips"] == 1 and report["per_clip"][0]["recovery_steps"] == 1


def test_render_a_shipped_clip(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    from pushstep.motion.clip import Clip, load_clip
    from pushstep.motion.render import render_clip, render_strip

    clip = load_clip(shipped_dataset_dir() / "push_a000_f200_wall.npz")
    short = Clip(fps=clip.fps, root_pos=clip.root_pos[30:36], root_quat=clip.root_quat[30:36],
                 joint_angles=clip.joint_angles[30:36], meta=clip.meta)
    video = render_clip(short, tmp_path / "c.mp4", width=160, height=120)
    assert video.stat().st_size > 1000
    strip = render_strip(short, tmp_path / "s.png", [0.0, 0.1], width=80, height=100)
    assert strip.stat().st_size > 500


def test_errors_are_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"nope")
    assert main(["motions", "render", str(bad), "--out", str(tmp_path / "x.mp4")]) == 2
    assert main(["motions", "check", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("pushstep: error:") for line in err)
