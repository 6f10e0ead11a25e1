"""The ``pushstep`` command line. Every command that writes results takes ``--json FILE`` (atomic)."""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from pushstep.io.atomic import write_json


class OneLineParser(argparse.ArgumentParser):
    """Reports bad arguments as one line on stderr and exit code 2 (no usage dump)."""

    def error(self, message: str):
        self.exit(2, f"pushstep: error: {message.splitlines()[0]}\n")


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}")
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def cmd_info(args) -> int:
    from pushstep.body.skeleton import skeleton
    from pushstep.world.layouts import single
    from pushstep.world.scene import SceneConfig, build_scene
    sk = skeleton()
    scene = build_scene(single())
    data, index = scene.data, scene.index
    hands = [index.site["left_palm"][0], index.site["right_palm"][0]]
    payload = {
        "mass_kg": sk.mass, "height_m": float(data.site_xpos[index.site["head_top"][0], 2]),
        "dof": sk.dof, "bodies": list(sk.body_names), "joints": list(sk.joint_names),
        "neutral_hand_height_m": float(data.site_xpos[hands, 2].mean()),
        "timestep_s": SceneConfig().timestep_s, "control_hz": SceneConfig().control_hz,
        "kp": dict(zip(sk.joint_names, sk.kp.tolist())), "kd": dict(zip(sk.joint_names, sk.kd.tolist())),
        "torque_limit_Nm": dict(zip(sk.joint_names, sk.torque_limit.tolist())),
    }
    _emit(args, payload, ["mass_kg", "height_m", "dof", "neutral_hand_height_m", "timestep_s", "control_hz"])
    return 0


def _policy_controller(policy: str | None):
    if policy in (None, "none"):
        return None
    from pushstep.learn.policy import load_controller  # provided by the learning stack
    return load_controller(policy)


def cmd_push(args) -> int:
    from pushstep.experiments.push_trial import PushTrialConfig, run_push_trial
    config = PushTrialConfig(angle_deg=args.angle, force_N=args.force, duration_s=args.duration,
                             onset_s=args.onset, seconds=args.seconds, wall_distance_m=args.wall)
    result = run_push_trial(config, _policy_controller(args.policy), video_path=args.video)
    result["policy"] = args.policy
    _emit(args, result, ["fell", "fall_time_s", "max_com_displacement_m", "impulse_Ns", "steps"])
    return 0


def cmd_bench(args) -> int:
    from pushstep.experiments import bench
    if args.what == "physics":
        result = bench.bench_physics(agents=args.agents, seconds=args.seconds)
        result.update(bench.bench_batched(worlds=args.agents, seconds=args.seconds))
        keys = ["raw_physics_steps_per_s", "env_physics_steps_per_s", "ratio", "two_thread_physics_steps_per_s",
                "thread_speedup"]
    elif args.what == "crowd":
        result = bench.bench_crowd(args.agents_list, seconds=args.seconds)
        keys = ["rows"]
    elif args.what == "timestep":
        result = bench.bench_timestep(force_N=args.force)
        keys = ["speedup_1_120_over_1_240", "max_com_difference_m", "rows"]
    else:
        from pushstep.learn.cli import bench_train
        return bench_train(args)
    _emit(args, result, keys)
    return 0


def cmd_scene(args) -> int:
    from pushstep.world.layouts import make_layout
    from pushstep.world.scene import build_scene
    kwargs: dict = {}
    if args.layout != "single":
        kwargs["n"] = args.agents
    if args.layout in ("line", "column", "line_abreast", "grid"):
        kwargs["spacing"] = args.spacing
    if args.layout == "crowd":
        kwargs.update(density=args.density, seed=args.seed)
    layout = make_layout(args.layout, **kwargs)
    scene = build_scene(layout)
    payload = {"layout": layout.kind, "agents": layout.count, "positions": layout.positions,
               "headings": layout.headings, "bodies": scene.model.nbody, "geoms": scene.model.ngeom,
               "colours": int(scene.colours.max())}
    _emit(args, payload, ["layout", "agents", "bodies", "colours"])
    return 0


def cmd_demo(args) -> int:
    from pushstep.experiments.demo import run_demo
    outputs = run_demo(Path(args.out), policy=args.policy)
    for name, path in outputs.items():
        print(f"{name}: {path}")
    return 0


def _emit(args, payload: dict, summary_keys: list[str]) -> None:
    if getattr(args, "json", None):
        write_json(args.json, payload)
    for key in summary_keys:
        print(f"{key}: {payload[key]}")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="pushstep", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("info", help="humanoid facts")
    p.add_argument("--json")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("push", help="one push on one agent")
    p.add_argument("--angle", type=_finite, default=0.0, help="degrees relative to facing (0 = from behind)")
    p.add_argument("--force", type=_finite, default=100.0, help="newtons")
    p.add_argument("--duration", type=_finite, default=1.0, help="seconds")
    p.add_argument("--onset", type=_finite, default=1.0, help="seconds")
    p.add_argument("--seconds", type=_finite, default=5.0, help="simulated seconds")
    p.add_argument("--wall", type=_finite, default=None, help="wall distance ahead, m")
    p.add_argument("--policy", default="none", help="policy checkpoint, or 'none' for PD hold")
    p.add_argument("--json")
    p.add_argument("--video")
    p.set_defaults(func=cmd_push)

    p = sub.add_parser("scene", help="compose a scene from a layout and describe it")
    p.add_argument("--layout", default="single")
    p.add_argument("--agents", type=int, default=1)
    p.add_argument("--spacing", type=_finite, default=0.6)
    p.add_argument("--density", type=_finite, default=2.5)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json")
    p.set_defaults(func=cmd_scene)

    p = sub.add_parser("bench", help="throughput benchmarks")
    bench = p.add_subparsers(dest="what", required=True)
    b = bench.add_parser("physics")
    b.add_argument("--agents", type=int, default=64)
    b.add_argument("--seconds", type=_finite, default=2.0)
    b.add_argument("--json")
    b = bench.add_parser("crowd")
    b.add_argument("--agents", dest="agents_list", type=int, nargs="+", default=[16, 64, 128, 256])
    b.add_argument("--seconds", type=_finite, default=1.0)
    b.add_argument("--json")
    b = bench.add_parser("timestep")
    b.add_argument("--force", type=_finite, default=40.0)
    b.add_argument("--json")
    try:
        from pushstep.learn.cli import add_bench_train_arguments
        add_bench_train_arguments(bench.add_parser("train"))
    except ImportError:
        pass
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("demo", help="the main job: a push, a CoM plot and a video")
    p.add_argument("--out", default="out/demo")
    p.add_argument("--policy", default="default")
    p.set_defaults(func=cmd_demo)

    for module, adders in (("pushstep.motion.cli", ("add_motions_parser",)),
                           ("pushstep.learn.cli", ("add_train_parser", "add_eval_parser"))):
        try:
            imported = __import__(module, fromlist=list(adders))
        except ImportError:
            continue
        for adder in adders:
            if hasattr(imported, adder):
                getattr(imported, adder)(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ValueError as error:
        message = str(error).splitlines()[0] if str(error) else type(error).__name__
        print(f"pushstep: error: {message}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into e.g. `head`: not an error of ours
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
