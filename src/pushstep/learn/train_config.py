"""The typed config of a stage-1 pretraining run and its TOML files: defaults, reading (unknown keys are an
error), writing, the keys a resumed run may change, and the values that reproduce runs saved before a key existed.
"""
from __future__ import annotations

import copy
import dataclasses
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pushstep.learn.discriminator import DiscriminatorConfig
from pushstep.learn.env_config import EnvConfig
from pushstep.learn.nets import ActorConfig, CriticConfig
from pushstep.learn.ppo import PPOConfig
from pushstep.learn.rewards import WEIGHTS, RewardConfig

RESUME_MAY_CHANGE = ("total_samples", "checkpoint_minutes", "probe_every_iters", "torch_threads", "disc_lr",
                     "overlap_update", "actor.bf16_input_layer", "critic.bf16_input_layer", "actor.bf16_hidden_layers",
                     "critic.bf16_hidden_layers", "env.heading_limit_deg", "env.heading_offset_probability",
                     "env.heading_offset_deg", "env.reference_turn_share", "env.wall_probability",
                     "env.angle_focus_share", "env.angle_focus_memory", "env.angle_focus_floor",
                     "env.angle_focus_from_N",
                     "env.rewards.heading_progress_weight", "env.rewards.foot_slide_scale_m",
                     "env.rewards.quality_shares", "actor.min_std",
                     "ppo.smoothness_weight", "ppo.smoothness_samples", "ppo.smoothness_still_speed")
"""Config keys a resumed run may change (the budget, bookkeeping, the arithmetic precision of the hidden
layers, the discriminator's learning rate, which is the knob for a discriminator that wins too fast, and the
heading limit, start-heading offsets, the turning clips' share of reference starts, the share of neutral starts
with the wall (it acts on new episodes only), the heading shaping, the focus of push directions, the
foot-sliding scale and the quality terms' shares, which a fine-tuning run adds or tightens in steps, the
floor of the exploration std and the action-smoothness regulariser); any other change is refused.
A dotted key names a field of a section."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything a pretraining run depends on (one TOML file; sections env, ppo, actor, critic, disc)."""

    seed: int = 0
    """Seeds torch, numpy and the environment."""
    total_samples: int = 200_000_000
    """Sample budget: training stops after this many environment steps."""
    steps_per_iter: int = 64
    """Control steps per environment per iteration (samples per iteration = steps_per_iter * n_envs)."""
    torch_threads: int = 1
    """Torch intra-op threads of the update (with ``overlap_update`` the collector's scene threads run at the
    same time: on 2 cores more than 1 thread only adds contention)."""
    checkpoint_minutes: float = 5.0
    """Wall-clock interval between checkpoints (one is also written at the end)."""
    probe_every_iters: int = 25
    """Iterations between evaluations of the fixed probe set (deterministic policy)."""
    probe_angles_deg: tuple[float, ...] = (0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0)
    """Push directions of the probe set."""
    probe_forces_N: tuple[float, ...] = (100.0, 200.0)
    """Push magnitudes of the probe set."""
    probe_duration_s: float = 1.0
    """Push duration of the probe set."""
    motions_dir: str = ""
    """Folder of reference clips (``*.npz``, pushstep.motion format); "" = the packaged dataset. Where no clip
    is found, synthetic quiet-stance sway clips stand in (logged as such)."""
    disc_lr: float = 1e-5
    """Discriminator Adam learning rate."""
    disc_minibatch: int = 256
    """Real and fake windows per discriminator step."""
    disc_updates_per_iter: int = 2
    """Discriminator steps per iteration."""
    reward_weights: tuple[float, float, float] = WEIGHTS
    """Eq. 1 weights (imitation, balance, quality)."""
    reward_weights_warmup: tuple[float, float, float] | None = None
    """Eq. 1 weights at sample 0 of a run trained from scratch; they move linearly to ``reward_weights`` over
    ``reward_weights_warmup_samples`` and stay there. None: ``reward_weights`` throughout. A light imitation
    weight at first lets the policy find stepping before the discriminator, which rejects clumsy first steps,
    holds it to the clips' style (session 25)."""
    reward_weights_warmup_samples: int = 0
    """Length of that warm-up in samples (counted from the run's sample 0)."""
    split_quality: bool = False
    """Give r_quality's three terms (foot, heading, effort) a critic head each, weighted w_q times their
    ``env.rewards.quality_shares`` (1/3 each by default), so that each term's advantage is standardised on its
    own (as imitation's and balance's are); the total reward of Eq. 1 is unchanged. False: one quality head.
    Where r_foot barely varies next to r_effort, one standardised quality advantage carries little of the
    sliding. A run may take a one-head checkpoint with ``--init-from`` (its quality head is copied to the three)."""
    overlap_update: bool = True
    """Collect the next batch in a background thread while the networks update on this one (the data is then
    one update old). False: collect, then update."""
    fall_reward: float = -1.0
    """Reward of every column on the step that ends in a fall (as ICCGAN). Without it a column whose reward
    is ~0 for the policy (the imitation term once the discriminator wins) carries no survival signal, yet its
    standardised advantage keeps 60% of the weight."""
    env: EnvConfig = field(default_factory=lambda: EnvConfig(reference_start_probability=0.5, action_smoothing=0.5,
                                                             observe_heading=True,
                                                             rewards=RewardConfig(heading_wide_share=0.5)))
    """The training environment (half the episodes start from reference-clip states; PD targets low-passed; the
    start heading observed; r_heading half wide, RewardConfig.heading_wide_share)."""
    ppo: PPOConfig = field(default_factory=lambda: PPOConfig(
        epochs=5, minibatch_size=1024, actor_lr=1e-4, critic_lr=3e-4, actor_lr_min=1e-6, gamma=0.97))
    """PPO hyper-parameters (gamma 0.97: a fall shows ~1 s after the push; 0.95 looks ~0.7 s ahead). The actor
    lr is KL-adapted from 1e-4 (it settles at 3-8e-6). The symmetry loss (PPOConfig.symmetry_weight) is off:
    weight 1.0 from the 78.5M policy made it symmetric but no better in 7M samples (README)."""
    actor: ActorConfig = field(default_factory=lambda: ActorConfig(hidden=(256, 256), init_std=0.08, min_std=0.02,
                                                                   max_std=0.3, bf16_input_layer=True,
                                                                   bf16_hidden_layers=True))
    """Policy network (exploration std 0.08: at 0.03 the KL-adapted lr sat at 3-5e-6 and learning crawled; the
    observation layer in bfloat16: the update is 22% faster, the action means move by 0.4% of the std; the
    other hidden layer as well: 9% faster again, the means move by 0.2% of the std)."""
    critic: CriticConfig = field(default_factory=lambda: CriticConfig(hidden=(256, 256), bf16_input_layer=True,
                                                                      bf16_hidden_layers=True))
    """Multi-critic value network."""
    disc: DiscriminatorConfig = field(default_factory=lambda: DiscriminatorConfig(hidden=(256, 128), instance_noise=0.5))
    """Discriminator network (hinge with instance noise; DiscriminatorConfig.calibration_weight says why not
    calibrated)."""

    def __post_init__(self) -> None:
        if self.reward_weights_warmup is not None:
            if len(self.reward_weights_warmup) != len(self.reward_weights) or not all(
                    math.isfinite(w) and w >= 0 for w in self.reward_weights_warmup):
                raise ValueError(f"reward_weights_warmup must be {len(self.reward_weights)} finite weights >= 0, "
                                 f"got {self.reward_weights_warmup!r}")
        if self.ppo.first_step_bc_weight > 0 and not self.env.lead_leg_hindsight:
            raise ValueError("ppo.first_step_bc_weight needs env.lead_leg_hindsight (the collector marks the steps)")
        if not (isinstance(self.reward_weights_warmup_samples, int) and self.reward_weights_warmup_samples >= 0):
            raise ValueError(f"reward_weights_warmup_samples must be an integer >= 0, "
                             f"got {self.reward_weights_warmup_samples!r}")

    def weights_at(self, samples: int) -> tuple[float, ...]:
        """Eq. 1's (imitation, balance, quality) weights after ``samples`` samples of the run."""
        final = tuple(float(w) for w in self.reward_weights)
        if self.reward_weights_warmup is None or samples >= self.reward_weights_warmup_samples:
            return final
        share = samples / self.reward_weights_warmup_samples
        return tuple((1 - share) * float(w0) + share * w for w0, w in zip(self.reward_weights_warmup, final))

    @property
    def samples_per_iter(self) -> int:
        return self.steps_per_iter * self.env.n_envs


def _replace_nested(default: Any, values: dict[str, Any], where: str) -> Any:
    kwargs: dict[str, Any] = {}
    names = {f.name for f in dataclasses.fields(default)}
    unknown = set(values) - names
    if unknown:
        raise ValueError(f"config [{where}]: unknown keys {sorted(unknown)}")
    for name, value in values.items():
        current = getattr(default, name)
        if dataclasses.is_dataclass(current):
            kwargs[name] = _replace_nested(current, value, f"{where}.{name}")
        else:
            kwargs[name] = tuple(value) if isinstance(value, list) else value
    try:
        return dataclasses.replace(default, **kwargs)
    except TypeError as exc:
        raise ValueError(f"config [{where}]: {exc}") from None


def config_from_dict(values: dict[str, Any]) -> TrainConfig:
    return _replace_nested(TrainConfig(), values, "root")


ADDED_LATER: dict[tuple[str, ...], Any] = {
    ("env", "action_smoothing"): 0.0, ("disc", "instance_noise"): 0.0, ("env", "observe_heading"): False,
    ("actor", "bf16_input_layer"): False, ("critic", "bf16_input_layer"): False,
    ("actor", "bf16_hidden_layers"): False, ("critic", "bf16_hidden_layers"): False,
    ("env", "rewards", "heading_wide_share"): 0.0, ("env", "heading_limit_deg"): 0.0}
"""Keys (paths of section names, then the key) newer than some saved runs, with the value that reproduces a
run saved before the key existed (today's defaults differ)."""


def saved_config(values: dict[str, Any]) -> TrainConfig:
    """The config of a saved run (a checkpoint's ``config`` dict): keys it predates take their old value."""
    values = copy.deepcopy(values)
    for path, old_value in ADDED_LATER.items():
        table = values
        for section in path[:-1]:
            table = table.setdefault(section, {})
        table.setdefault(path[-1], old_value)
    return config_from_dict(values)


def read_toml(path: str | Path) -> dict[str, Any]:
    """The tables of a TOML config file (ValueError naming the file if it is missing or malformed)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"config: {path} does not exist")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"config: {path}: {exc}") from None


def slow_bf16_note(config: TrainConfig) -> str | None:
    """A one-line note if ``config`` multiplies in bfloat16 on a CPU without native bfloat16 (there those
    products run several times slower than in float32: 9x on session 14's AVX2 machine), else None."""
    from pushstep.learn.nets import cpu_has_native_bf16

    bf16 = [f"{section}.{flag}" for section in ("actor", "critic") for flag in ("bf16_input_layer", "bf16_hidden_layers")
            if getattr(getattr(config, section), flag)]
    if not bf16 or cpu_has_native_bf16():
        return None
    return (f"note: {', '.join(bf16)} on a CPU without native bfloat16: these products run several times slower "
            "than in float32; set them to false (a resume may)")


def load_config(path: str | Path | None) -> TrainConfig:
    """Read a TOML config; missing keys keep their defaults, unknown keys are an error."""
    return TrainConfig() if path is None else config_from_dict(read_toml(path))


def config_to_toml(config: Any) -> str:
    """The resolved config as TOML (scalars and lists first, then one table per nested config)."""
    def render(value: Any) -> str:
        if isinstance(value, bool):
            return "true" if value else "false"
        if isinstance(value, (tuple, list)):
            return "[" + ", ".join(render(v) for v in value) + "]"
        if isinstance(value, str):
            return json.dumps(value)
        if value is None:
            raise ValueError("TOML has no null")
        return repr(value)

    lines: list[str] = []

    def emit(obj: Any, section: str) -> None:
        nested = []
        if section:
            lines.append(f"\n[{section}]")
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if dataclasses.is_dataclass(value):
                nested.append((f.name, value))
            elif value is not None:
                lines.append(f"{f.name} = {render(value)}")
        for name, value in nested:
            emit(value, f"{section}.{name}" if section else name)

    emit(config, "")
    return "\n".join(lines).lstrip() + "\n"


def with_resumable_keys(saved: TrainConfig, config: TrainConfig) -> TrainConfig:
    """``saved`` with every :data:`RESUME_MAY_CHANGE` key taken from ``config``."""
    def take(mine, theirs, path: list[str]):
        head, rest = path[0], path[1:]
        value = getattr(theirs, head) if not rest else take(getattr(mine, head), getattr(theirs, head), rest)
        return dataclasses.replace(mine, **{head: value})

    for key in RESUME_MAY_CHANGE:
        saved = take(saved, config, key.split("."))
    return saved
