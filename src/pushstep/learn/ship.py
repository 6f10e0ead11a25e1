"""``pushstep train ship RUN_DIR``: make a run's policy the default of every command that takes ``--policy``.

Writes into ``policies/`` (or ``--out``): ``pretrain.pt`` (the run's ``policy.pt``), ``pretrain.toml`` (the full
training config), ``pretrain_history.json`` (the probe-set curve, cumulative over the run's lineage) and
``pretrain_curve.png`` (that curve against samples); for a distilled policy also ``pretrain_distill.toml``
(:mod:`pushstep.learn.distill`). Every file is written to a temporary name and renamed.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import torch

from pushstep.io.atomic import atomic_write, write_json

POLICY_KEYS = ("actor", "actor_config", "obs_dim", "act_dim", "env_config", "config_toml")


def plot_training_curve(history: list[dict], path: Path, title: str) -> Path:
    """Probe-set success rate and curriculum F_max against samples (the training hours per million in the title)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    samples = [h["samples"] / 1e6 for h in history]
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    ax.plot(samples, [h["probe/success_rate"] for h in history], lw=1, color="tab:blue")
    ax.set_xlabel("samples (millions)")
    ax.set_ylabel("probe success (100 and 200 N, 8 directions)", color="tab:blue")
    ax.set_ylim(-0.02, 1.02)
    right = ax.twinx()
    right.plot(samples, [h["curriculum/force_max_N"] for h in history], lw=1, color="tab:orange")
    right.set_ylabel("curriculum F_max (N)", color="tab:orange")
    hours = [h["wall_h"] for h in history]
    if samples[-1] > samples[0]:
        rate = (hours[-1] - hours[0]) / (samples[-1] - samples[0])
        title = f"{title}\n{rate:.3f} h of training per million samples"
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    return path


def ship_policy(run_dir: str | Path, out_dir: str | Path = "policies") -> dict[str, Path]:
    """Copy the policy of ``run_dir`` (a training run folder) into ``out_dir`` as the shipped policy."""
    run = Path(run_dir)
    policy_path, history_path = run / "policy.pt", run / "history.json"
    for needed in (policy_path, history_path):
        if not needed.is_file():
            raise ValueError(f"ship: {needed} not found (RUN_DIR must be a training run folder)")
    payload = torch.load(policy_path, map_location="cpu", weights_only=False)
    missing = [k for k in POLICY_KEYS if k not in payload]
    if missing:
        raise ValueError(f"ship: {policy_path} lacks {', '.join(missing)}")
    history = json.loads(history_path.read_text())
    if not history:
        raise ValueError(f"ship: {history_path} is empty (the run has not reached a probe yet)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = {"policy": out / "pretrain.pt", "config": out / "pretrain.toml",
               "history": out / "pretrain_history.json", "curve": out / "pretrain_curve.png"}
    atomic_write(written["policy"], lambda tmp: shutil.copyfile(policy_path, tmp))
    atomic_write(written["config"], lambda tmp: Path(tmp).write_text(payload["config_toml"]))
    distilled = out / "pretrain_distill.toml"
    if "distill_config_toml" in payload:  # a distilled policy: the config of its distillation too
        atomic_write(distilled, lambda tmp: Path(tmp).write_text(payload["distill_config_toml"]))
        written["distill_config"] = distilled
    elif distilled.exists():
        distilled.unlink()  # left by an earlier shipped policy
    write_json(written["history"], history)
    title = f"{run.name}: {payload.get('samples', 0) / 1e6:.1f}M samples, {payload.get('wall_s', 0.0) / 3600:.2f} h"
    plot_training_curve(history, written["curve"], title)
    return written
