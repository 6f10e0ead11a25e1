"""The ``pushstep motions`` command group: build, check, import, render.

The lead's ``pushstep.cli`` registers it with ``add_motions_parser(subparsers)``; every handler
returns an exit code, and a ValueError from the API becomes ``pushstep: error: ...`` and exit 2.
``python -m pushstep.motion.cli motions ...`` runs it standalone.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Callable


def _guard(handler: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        try:
            return handler(args)
        except ValueError as exc:
            message = " ".join(str(exc).split())
            print(f"pushstep: error: {message}", file=sys.stderr)
            return 2
    run.__name__ = handler.__name__
    return run


def _build(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from pushstep.motion.synth import SynthConfig, build_dataset

    def progress(done: int, total: int, name: str) -> None:
        if not args.quiet:
            print(f"[{done}/{total}] {name}", file=sys.stderr)

    cfg = SynthConfig()
    if args.angles:
        cfg = replace(cfg, angles_deg=tuple(args.angles))
    if args.forces:
        cfg = replace(cfg, forces_N=tuple(args.forces))
    if args.durations:
        if min(args.durations) <= 0:
            raise ValueError("--durations must be positive seconds")
        cfg = replace(cfg, push_durations_s=tuple(args.durations))
    if args.turns is not None:
        if any(not math.isfinite(x) or x == 0.0 for x in args.turns):
            raise ValueError("--turns must be non-zero degrees")
        cfg = replace(cfg, turns=replace(cfg.turns, turns_deg=tuple(args.turns)))
    if args.walls != "both":
        cfg = replace(cfg, walls=(args.walls == "wall",))
    paths = build_dataset(args.out, cfg, seed=args.seed, progress=progress)
    print(f"wrote {len(paths)} clips to {args.out}")
    return 0


def _check(args: argparse.Namespace) -> int:
    from pushstep.io.atomic import write_json
    from pushstep.motion.check import check_directory

    report = check_directory(args.dir)
    if args.json:
        write_json(args.json, report)
    summary = {k: v for k, v in report.items() if k not in ("per_clip", "step_length_vs_impulse")}
    for key, value in summary.items():
        print(f"{key}: {value}")
    return 0


def _import(args: argparse.Namespace) -> int:
    from pushstep.motion.bvh import import_bvh
    from pushstep.motion.clip import save_clip

    clip = import_bvh(args.file, mapping=args.map, fps=args.fps)
    save_clip(args.out, clip)
    print(f"wrote {args.out}: {clip.n_frames} frames at {clip.fps:g} fps ({clip.meta.extra.get('mapping')})")
    return 0


def _render(args: argparse.Namespace) -> int:
    from pushstep.motion.clip import load_clip
    from pushstep.motion.render import render_clip

    clip = load_clip(args.clip)
    render_clip(clip, args.out, width=args.width, height=args.height, wall=not args.no_wall)
    print(f"wrote {args.out}")
    return 0


def add_motions_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``motions {build,check,import,render}`` on ``subparsers``; sets ``func`` per command."""
    motions = subparsers.add_parser("motions", help="reference motions: build, check, import, render")
    sub = motions.add_subparsers(dest="motions_command", required=True)

    p = sub.add_parser("build", help="generate the push-recovery dataset")
    p.add_argument("--out", required=True, type=Path, help="output directory for the .npz clips")
    p.add_argument("--seed", type=int, default=0, help="seed of the per-clip variation")
    p.add_argument("--angles", type=float, nargs="+", help="push angles, degrees (default 0 45 ... 315)")
    p.add_argument("--forces", type=float, nargs="+", help="push forces, N (default 70 110 150 200)")
    p.add_argument("--durations", type=float, nargs="+", help="push durations, s (default 0.2 1.0)")
    p.add_argument("--walls", choices=("both", "wall", "open"), default="both", help="wall variants")
    p.add_argument("--turns", type=float, nargs="*", help="stepping turns in place, degrees (+ left; default "
                   "+-30 +-60 +-90 +-135; no values: none)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_guard(_build))

    p = sub.add_parser("check", help="measure foot penetration, sliding, limits, steps vs XCoM")
    p.add_argument("dir", type=Path, help="directory of .npz clips")
    p.add_argument("--json", type=Path, help="write the full report here")
    p.set_defaults(func=_guard(_check))

    p = sub.add_parser("import", help="retarget a BVH file onto our humanoid")
    p.add_argument("file", type=Path, help="input .bvh")
    p.add_argument("--out", required=True, type=Path, help="output .npz clip")
    p.add_argument("--map", default=None,
                   help="joint-name mapping: cmu, lafan1, generic, or a JSON file {our_body: bvh_joint}; "
                        "default: detected from the joint names")
    p.add_argument("--fps", type=float, default=30.0, help="output frame rate")
    p.set_defaults(func=_guard(_import))

    p = sub.add_parser("render", help="render a clip to MP4")
    p.add_argument("clip", type=Path, help="input .npz clip")
    p.add_argument("--out", required=True, type=Path, help="output .mp4")
    p.add_argument("--width", type=int, default=480)
    p.add_argument("--height", type=int, default=360)
    p.add_argument("--no-wall", action="store_true", help="omit the wall even if the clip has one")
    p.set_defaults(func=_guard(_render))
    return motions


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="pushstep")
    add_motions_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
