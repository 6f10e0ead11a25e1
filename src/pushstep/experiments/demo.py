"""``make demo``: one push on one agent, with the default policy when one is shipped, else PD hold;
writes the trial's JSON, a CoM plot and an MP4."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from pushstep.experiments.push_trial import PushTrialConfig, run_push_trial
from pushstep.io.atomic import atomic_write, write_json


def default_policy_path() -> Path | None:
    try:
        from pushstep.learn.policy import default_policy_path as shipped
    except ImportError:
        return None
    return shipped()


def plot_com(result: dict, path: Path, title: str) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = np.asarray(result["time_s"])
    com = np.asarray(result["com"])
    velocity = np.asarray(result["com_velocity"])
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for k, label in enumerate("xyz"):
        axes[0].plot(t, com[:, k] - (com[0, k] if k < 2 else 0.0), label=f"CoM {label}")
        axes[1].plot(t, velocity[:, k], label=f"v {label}")
    for ax in axes:
        onset, end = result["onset_s"], result["onset_s"] + result["duration_s"]
        ax.axvspan(onset, end, color="orange", alpha=0.2, label="push")
        if result["fall_time_s"] is not None:
            ax.axvline(result["fall_time_s"], color="red", ls="--", label="fall")
        ax.set_xlabel("time (s)")
        ax.legend(fontsize=7)
    axes[0].set_ylabel("CoM displacement / height (m)")
    axes[1].set_ylabel("CoM velocity (m/s)")
    fig.suptitle(title)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    return path


def run_demo(out: Path, policy: str | None = "default", force_N: float = 100.0) -> dict[str, Path]:
    out.mkdir(parents=True, exist_ok=True)
    policy_path = default_policy_path() if policy == "default" else (None if policy in (None, "none") else Path(policy))
    controller = None
    if policy_path is not None:
        from pushstep.learn.policy import load_controller
        controller = load_controller(policy_path)
    config = PushTrialConfig(angle_deg=0.0, force_N=force_N, duration_s=1.0, onset_s=1.0, seconds=5.0)
    video = out / "push.mp4"
    result = run_push_trial(config, controller, video_path=video)
    who = f"policy {policy_path.name}" if policy_path else "PD hold (no trained policy shipped yet)"
    result["policy"] = str(policy_path) if policy_path else "none"
    write_json(out / "push.json", result)
    plot = plot_com(result, out / "com.png", f"{force_N:.0f} N push from behind for 1 s, {who}: "
                    f"{'fell' if result['fell'] else 'recovered'}")
    return {"json": out / "push.json", "plot": plot, "video": video}
