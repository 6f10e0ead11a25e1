"""Argument parsers of ``pushstep train pretrain``, ``pushstep eval pretrain`` and ``pushstep bench train``.

The lead's ``pushstep.cli`` wires them in: ``add_train_parser(subparsers)`` and ``add_eval_parser(subparsers)``
add the ``train`` and ``eval`` command groups (each sets ``func``); ``bench_train(args)`` runs the benchmark
for a ``bench train`` sub-command whose parser :func:`add_bench_train_arguments` fills. Every handler returns
an exit code; a ValueError propagates to ``pushstep.cli.main``, which makes it exit 2 with one line.
"""
from __future__ import annotations

import argparse


def _train_pretrain(args: argparse.Namespace) -> int:
    from pushstep.learn.train import train_pretrain
    from pushstep.learn.train_config import load_config

    train_pretrain(load_config(args.config), args.out, resume=args.resume, init_from=args.init_from,
                   actor_from=args.actor_from)
    return 0


def _train_distill(args: argparse.Namespace) -> int:
    from pushstep.learn.distill import distill, load_distill_config

    distill(load_distill_config(args.config), args.teacher, args.out, resume=args.resume)
    return 0


def _train_ship(args: argparse.Namespace) -> int:
    from pushstep.learn.ship import ship_policy

    written = ship_policy(args.run_dir, args.out)
    print(" ".join(str(path) for path in written.values()))
    return 0


def add_train_parser(subparsers) -> argparse.ArgumentParser:
    """``train pretrain [--config F] --out RUN_DIR [--resume]``, ``train distill [--teacher P] [--config F] --out
    RUN_DIR [--resume]`` and ``train ship RUN_DIR [--out DIR]``."""
    train = subparsers.add_parser("train", help="train policies")
    sub = train.add_subparsers(dest="train_command", required=True)
    pre = sub.add_parser("pretrain", help="stage 1: ICCGAN + multi-critic PPO push recovery")
    pre.add_argument("--config", default=None, help="TOML config (default: built-in defaults; see configs/)")
    pre.add_argument("--out", required=True, help="run directory (checkpoints, TensorBoard, config)")
    pre.add_argument("--resume", action="store_true", help="continue from RUN_DIR/checkpoint.pt")
    pre.add_argument("--init-from", default=None, metavar="CHECKPOINT",
                     help="start a new run from another run's networks (counters stay cumulative)")
    pre.add_argument("--actor-from", default=None, metavar="POLICY",
                     help="with --init-from: take the actor from this policy file (e.g. a distilled one), with a "
                          "fresh actor optimiser; its own samples and hours are added")
    pre.set_defaults(func=_train_pretrain)
    dis = sub.add_parser("distill", help="mirror distillation: one actor that answers pushes from both sides as "
                                         "the teacher does on its better side (DAgger)")
    dis.add_argument("--teacher", default="policies/pretrain.pt", help="policy.pt or checkpoint.pt to distil "
                                                                      "(default: policies/pretrain.pt)")
    dis.add_argument("--config", default=None, help="TOML distill config (default: built-in; see configs/)")
    dis.add_argument("--out", required=True, help="run directory (checkpoint, policy, TensorBoard, config)")
    dis.add_argument("--resume", action="store_true", help="continue from RUN_DIR/checkpoint.pt")
    dis.set_defaults(func=_train_distill)
    ship = sub.add_parser("ship", help="make a run's policy the default (policies/pretrain.pt, config, curve)")
    ship.add_argument("run_dir", help="training run folder (policy.pt, history.json)")
    ship.add_argument("--out", default="policies", help="destination folder (default: policies)")
    ship.set_defaults(func=_train_ship)
    return train


def _eval_pretrain(args: argparse.Namespace) -> int:
    from pushstep.experiments.pretrain_eval import evaluate
    from pushstep.io.atomic import write_json

    result = evaluate(args.policy, seed=args.seed, angles=args.angles, forces=args.forces,
                      durations=args.durations, out_dir=args.out, bisection=args.max_push)
    write_json(args.json, result)
    keys = ("trials", "success_rate", "success_rate_le_200N", "max_push_N", "heading_dev_deg", "foot_sliding_cm",
            "foot_slip_cm")
    print(" ".join(f"{k}={result[k]:.4g}" if isinstance(result[k], float) else f"{k}={result[k]}" for k in keys))
    return 0


def add_eval_parser(subparsers) -> argparse.ArgumentParser:
    """``eval pretrain [--policy P] [--seed S] [--angles ...] [--forces ...] [--durations ...] --json F [--out DIR]
    [--no-max-push]``."""
    from pushstep.experiments.pretrain_eval import TABLE1_ANGLES, TABLE1_DURATIONS, TABLE1_FORCES

    ev = subparsers.add_parser("eval", help="evaluate policies")
    sub = ev.add_subparsers(dest="eval_command", required=True)
    pre = sub.add_parser("pretrain", help="Table 1 metrics, maximum push, Figure 4")
    pre.add_argument("--policy", default=None, help="policy.pt or checkpoint.pt (default: policies/pretrain.pt)")
    pre.add_argument("--seed", type=int, default=0)
    pre.add_argument("--angles", type=float, nargs="+", default=list(TABLE1_ANGLES), help="degrees")
    pre.add_argument("--forces", type=float, nargs="+", default=list(TABLE1_FORCES), help="newtons")
    pre.add_argument("--durations", type=float, nargs="+", default=list(TABLE1_DURATIONS), help="seconds")
    pre.add_argument("--json", required=True, help="results file")
    pre.add_argument("--out", default=None, help="folder for Figure 4 and the MP4")
    pre.add_argument("--no-max-push", dest="max_push", action="store_false",
                     help="skip the maximum-push bisection (max_push_N = null; the grid's keys only, ~8x faster)")
    pre.set_defaults(func=_eval_pretrain)
    add_eval_turning_parser(sub)
    back = sub.add_parser("turnback", help="do standing agents, told they have turned, turn back to their start "
                                           "heading?")
    back.add_argument("--policy", default=None, help="policy.pt or checkpoint.pt (default: policies/pretrain.pt)")
    back.add_argument("--offsets", type=float, nargs="+", default=None,
                      help="degrees the agents stand off their start heading (default -90 -60 -30 30 60 90)")
    back.add_argument("--seconds", type=float, default=6.0)
    back.add_argument("--seed", type=int, default=0)
    back.add_argument("--json", required=True, help="results file")
    back.set_defaults(func=_eval_turnback)
    falls = sub.add_parser("falls", help="where a policy falls in its training env at a fixed curriculum F_max "
                                         "(by push force, impulse, direction, start kind)")
    falls.add_argument("--policy", default=None, help="policy.pt or checkpoint.pt (default: policies/pretrain.pt)")
    falls.add_argument("--force-max", type=float, required=True, help="curriculum F_max to hold, newtons")
    falls.add_argument("--episodes", type=int, default=800)
    falls.add_argument("--seed", type=int, default=0)
    falls.add_argument("--json", required=True, help="results file")
    falls.set_defaults(func=_eval_falls)
    summary = sub.add_parser("summary", help="pool one policy's `eval pretrain` results over seeds (Wilson interval)")
    summary.add_argument("results", nargs="+", help="`eval pretrain --json` files, one per seed")
    summary.add_argument("--target", type=float, default=0.95, help="success_rate_le_200N to clear")
    summary.add_argument("--json", default=None, help="results file")
    summary.set_defaults(func=_eval_summary)
    return ev


def _eval_summary(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from pushstep.experiments.eval_summary import summarise
    from pushstep.io.atomic import write_json

    results = []
    for name in args.results:
        path = Path(name)
        if not path.is_file():
            raise ValueError(f"summary: {path} does not exist")
        try:
            results.append(json.loads(path.read_text()))
        except json.JSONDecodeError as error:
            raise ValueError(f"summary: {path} is not JSON ({error.msg}, line {error.lineno})")
        if not isinstance(results[-1], dict):
            raise ValueError(f"summary: {path} is not an `eval pretrain` result")
    summary = summarise(results, target=args.target)
    if args.json:
        write_json(args.json, summary)
    low, high = summary["success_ci95"]
    per_seed = summary["success_rate_le_200N_by_seed"]
    print(f"seeds {len(summary['seeds'])}, trials_le_200N {summary['trials_le_200N']}: success_rate_le_200N "
          f"{summary['success_rate_le_200N']:.4f} (95% {low:.3f}-{high:.3f}; seeds {per_seed['min']:.3f}-"
          f"{per_seed['max']:.3f}), clears {summary['target']:g}: {summary['clears_target']} "
          f"(at 95%: {summary['clears_target_ci95']})")
    units = (("max_push_N", "N"), ("heading_dev_deg", "deg"), ("foot_sliding_cm", "cm"), ("foot_slip_cm", "cm"))
    for key, unit in units:
        spread = summary[key]
        if spread is None:
            print(f"{key}: not measured" + (" (eval pretrain --no-max-push)" if key == "max_push_N" else ""))
            continue
        print(f"{key}: {spread['mean']:.1f} {unit} ({spread['min']:.1f}-{spread['max']:.1f})")
    phases = summary["foot_slip_cm_by_phase"]
    if phases is not None:
        print("foot_slip_cm_by_phase: " + ", ".join(f"{phase} {cm:.1f} cm" for phase, cm in phases.items()))
    symmetric = summary["symmetric_start_success"]
    if symmetric is not None:
        print(f"symmetric_start_success (no start noise, straight behind and in front, 100-200 N): "
              f"{symmetric['mean']:.2f} ({symmetric['min']:.2f}-{symmetric['max']:.2f})")
    return 0


def _eval_falls(args: argparse.Namespace) -> int:
    from pushstep.experiments.pretrain_eval import DEFAULT_POLICY, load_policy
    from pushstep.io.atomic import write_json
    from pushstep.learn.fall_census import fall_census
    from pushstep.learn.train import load_reference
    from pushstep.learn.train_config import TrainConfig

    actor, env_config, _ = load_policy(args.policy or DEFAULT_POLICY)
    reference = None
    if env_config.reference_start_probability > 0:
        reference = load_reference(TrainConfig(env=env_config))[1]  # the packaged clips' frames
    result = fall_census(actor, env_config, args.force_max, args.episodes, args.seed, reference)
    result["policy"] = str(args.policy or DEFAULT_POLICY)
    write_json(args.json, result)
    pushed = result["neutral_pushed"]
    print(f"episodes {result['episodes']}, fall_rate {result['fall_rate']:.3f}; neutral pushed "
          f"{pushed['episodes']} fell {pushed['fall_rate'] or 0.0:.3f}; by force: " + ", ".join(
              f"{r['low']:g}-{r['high']:g} N {r['fall_rate']:.2f} ({r['episodes']})"
              for r in result["pushed_by_force_N"] if r["episodes"]))
    return 0


def _eval_turnback(args: argparse.Namespace) -> int:
    from pushstep.experiments.pretrain_eval import DEFAULT_POLICY, deterministic, load_policy
    from pushstep.io.atomic import write_json
    from pushstep.learn.turn_back import DEFAULT_OFFSETS_DEG, mid_turn_trials, turn_back_trials

    actor, env_config, _ = load_policy(args.policy or DEFAULT_POLICY)
    policy = deterministic(actor)
    result = turn_back_trials(policy, args.offsets or DEFAULT_OFFSETS_DEG, env_config, args.seconds, args.seed)
    result["policy"] = str(args.policy or DEFAULT_POLICY)
    result["mid_turn"] = mid_turn_trials(policy, env_config, args.seconds, args.seed)
    write_json(args.json, result)
    mid = result["mid_turn"]
    print(" ".join(f"{o:g}->{f:.1f}" for o, f in zip(result["offsets_deg"], result["final_deg"])),
          f"mean_undone_fraction={result['mean_undone_fraction']:.3f}", f"fell={sum(result['fell'])}",
          f"mid_turn_completed_fraction={mid['completed_fraction']}", f"mid_turn_fell={sum(mid['fell'])}")
    return 0


def add_bench_train_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("--config", default=None,
                        help="TOML config (default: the shipped policy's, policies/pretrain.toml)")
    parser.add_argument("--iterations", type=int, default=20)
    parser.add_argument("--json", default=None, help="results file")
    return parser


def bench_train(args: argparse.Namespace) -> int:
    """Handler of ``bench train``: prints and (with --json) writes samples_per_s, physics_fraction,
    update_fraction and ratio_to_raw_physics."""
    from pushstep.io.atomic import write_json
    from pushstep.learn.bench import bench_train as run

    result = run(getattr(args, "config", None), iterations=getattr(args, "iterations", 20))
    if getattr(args, "json", None):
        write_json(args.json, result)
    print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in result.items()))
    return 0


def _eval_turning(args: argparse.Namespace) -> int:
    from pushstep.io.atomic import write_json
    from pushstep.learn.turn_probe import turning_scores

    result = turning_scores(args.checkpoint, args.motions, args.yaw_rates)
    write_json(args.json, result)
    for row in result["rates"]:
        print(f"yaw rate {row['yaw_rate_deg_s']:g} deg/s: r_imit {row['r_imit_mean']:.3f}, "
              f"at -1 {row['share_at_minus_1']:.3f}, above 0 {row['share_above_0']:.3f}")
    return 0


def add_eval_turning_parser(eval_subparsers) -> argparse.ArgumentParser:
    """``eval turning --checkpoint RUN/checkpoint.pt [--motions DIR] [--yaw-rates ...] --json F``."""
    from pushstep.learn.turn_probe import DEFAULT_RATES_DEG_S

    turning = eval_subparsers.add_parser("turning", help="how a run's discriminator scores the clips turned at "
                                                        "constant yaw rates")
    turning.add_argument("--checkpoint", required=True, help="training checkpoint.pt (holds the discriminator)")
    turning.add_argument("--motions", default=None, help="clip folder (default: the packaged dataset)")
    turning.add_argument("--yaw-rates", type=float, nargs="+", default=list(DEFAULT_RATES_DEG_S), help="deg/s")
    turning.add_argument("--json", required=True, help="results file")
    turning.set_defaults(func=_eval_turning)
    return turning
