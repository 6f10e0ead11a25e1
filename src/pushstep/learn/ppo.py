"""Multi-critic PPO: generalised advantage estimation per reward column, advantage combination, updater."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import nn

from pushstep.learn.exploration_noise import behaviour_log_prob
from pushstep.learn.mirror import SignedPermutation, symmetry_loss
from pushstep.learn.smoothness import second_difference_loss
from pushstep.learn.nets import GaussianPolicy, MultiCritic


def gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    dones: torch.Tensor,
    timeouts: torch.Tensor,
    gamma: float,
    lam: float,
    next_values_at_timeout: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Generalised advantage estimation, independently for each reward column.

    Args:
        rewards: ``(T, N, K)`` reward of step ``t`` per environment and column.
        values: ``(T + 1, N, K)`` value of the observation each step starts from; ``values[T]`` is the value of
            the observation after the last step.
        dones: ``(T, N)`` bool, the episode ended at step ``t`` by a terminal event (fall): no bootstrap.
        timeouts: ``(T, N)`` bool, the episode was cut at step ``t`` by the time limit: bootstrap from the
            value of the final observation before the reset. Where both flags are set the fall wins.
        gamma: discount factor.
        lam: GAE lambda.
        next_values_at_timeout: ``(T, N, K)`` value of the final (pre-reset) observation, read where
            ``timeouts`` is set. If None, ``values[t + 1]`` is used there, which is only right when the caller
            stored pre-reset values.

    Returns:
        ``(advantages, returns)``, both ``(T, N, K)``, with ``returns = advantages + values[:T]``.
    """
    num_steps = rewards.shape[0]
    if values.shape[0] != num_steps + 1:
        raise ValueError("values must have one more step than rewards")
    fell = dones.to(torch.bool)[..., None]
    timed_out = timeouts.to(torch.bool)[..., None] & ~fell
    bootstrap = values[1:]
    if next_values_at_timeout is not None:
        bootstrap = torch.where(timed_out, next_values_at_timeout, bootstrap)
    next_values = torch.where(fell, torch.zeros_like(bootstrap), bootstrap)
    deltas = rewards + gamma * next_values - values[:-1]
    continues = (~(fell | timed_out)).to(rewards.dtype)

    advantages = torch.zeros_like(rewards)
    running = torch.zeros_like(rewards[0])
    for t in reversed(range(num_steps)):
        running = deltas[t] + gamma * lam * continues[t] * running
        advantages[t] = running
    return advantages, advantages + values[:-1]


def combine_advantages(advantages: torch.Tensor, weights: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """Standardise each column of ``advantages (B, K)`` (mean 0, population std 1) and sum with ``weights (K,)``."""
    mean = advantages.mean(dim=0, keepdim=True)
    std = advantages.std(dim=0, correction=0, keepdim=True)
    standardised = (advantages - mean) / (std + eps)
    return standardised @ weights.to(advantages.dtype)


def adam(params, lr: float) -> torch.optim.Adam:
    """Adam with the fused kernel (one pass over all parameters: 4x faster than the per-tensor loop here)."""
    return torch.optim.Adam(params, lr=lr, fused=True)


def load_adam_state(optimizer: torch.optim.Optimizer, state: dict) -> None:
    """``optimizer.load_state_dict(state)``, keeping the fused kernel: a state dict carries its optimiser's
    implementation flags, and checkpoints older than :func:`adam` would switch it back to the slow loop."""
    optimizer.load_state_dict(state)
    for group in optimizer.param_groups:
        group["fused"], group["foreach"] = True, None


@dataclass
class PPOConfig:
    """Hyper-parameters of :class:`PPOUpdater` (defaults follow ICCGAN where it states them)."""

    epochs: int = 5
    """Passes over each batch."""
    minibatch_size: int = 256
    """Samples per gradient step."""
    clip_ratio: float = 0.2
    """PPO probability-ratio clip epsilon."""
    actor_lr: float = 5e-6
    """Initial actor learning rate (Adam)."""
    critic_lr: float = 1e-4
    """Critic learning rate (Adam)."""
    max_grad_norm: float = 1.0
    """Gradient-norm clip applied separately to actor and critic."""
    target_kl: float | None = 0.01
    """KL-adaptive actor lr: after each epoch halve lr if mean approx KL > 2 * target_kl, multiply it by 1.5
    if KL < target_kl / 2. None keeps the lr fixed."""
    actor_lr_min: float = 1e-7
    """Lower bound of the adaptive actor lr."""
    actor_lr_max: float = 1e-3
    """Upper bound of the adaptive actor lr."""
    clip_value_loss: bool = False
    """If True, clip the value change around the old prediction (same epsilon as the policy, in normalised
    units) and take the larger of the clipped and unclipped squared errors."""
    normalize_returns: bool = True
    """If True the critic regresses returns normalised per column by running statistics (PopArt-lite)."""
    entropy_coef: float = 0.0
    """Entropy bonus weight (ICCGAN uses none)."""
    symmetry_weight: float = 0.0
    """Weight of the mirror-symmetry loss on the actor (:func:`pushstep.learn.mirror.symmetry_loss`, needs the
    updater's ``obs_mirror``); 0 = off."""
    symmetry_samples: int = 256
    """The symmetry loss of a minibatch is estimated on its first ``symmetry_samples`` samples (a random subset:
    minibatches are random) to bound its cost, an extra actor pass."""
    smoothness_weight: float = 0.0
    """Weight of the temporal smoothness loss on the actor's mean action
    (:func:`pushstep.learn.smoothness.second_difference_loss`, needs ``PPOBatch.interior``); 0 = off."""
    smoothness_samples: int = 256
    """Each minibatch step estimates the smoothness loss on this many interior samples drawn at random from the
    whole batch (three extra actor passes over them)."""
    smoothness_still_speed: float = 0.0
    """> 0: the smoothness loss only on samples of agents standing still, both feet down and the horizontal CoM
    speed below this (m/s; :func:`pushstep.learn.smoothness.quiet_steps`); 0 = on every interior sample."""
    first_step_bc_weight: float = 0.0
    """Weight of a behaviour-cloning loss toward the agent's own sampled actions on ``PPOBatch.first_steps`` (the
    steps from a push's onset on the sagittal line to the agent's first one-foot step) where the combined advantage
    is positive: the mean of ((mean action - action) / std)^2 over samples and joints, std held fixed (a
    self-imitation of the steps that went better than expected). With ``EnvConfig.lead_leg_hindsight`` the
    observed leg of those steps is the leg that stepped, so this ties the choice of leg to it directly; PPO's own
    gradient there is a few dozen of 4096 samples, drowned by the others' noise. 0 = off."""
    gamma: float = 0.95
    """Discount factor used by :meth:`PPOUpdater.advantages`."""
    lam: float = 0.95
    """GAE lambda used by :meth:`PPOUpdater.advantages`."""


def own_action_loss(dist: torch.distributions.Normal, actions: torch.Tensor) -> torch.Tensor:
    """Behaviour cloning of ``actions`` by the mean of ``dist``: the mean over samples and joints of
    ((mean - action) / std)^2, the std held fixed (so the loss moves the mean, not the exploration noise)."""
    return ((dist.mean - actions) / dist.stddev.detach()).square().mean()


@dataclass
class PPOBatch:
    """One batch of flattened rollout samples (``B = T * N``)."""

    obs: torch.Tensor
    """``(B, obs_dim)`` raw actor observations."""
    actions: torch.Tensor
    """``(B, act_dim)`` actions taken."""
    logp: torch.Tensor
    """``(B,)`` log-density of the actions under the behaviour policy."""
    advantages: torch.Tensor
    """``(B, K)`` per-column advantages (from :func:`gae`)."""
    returns: torch.Tensor
    """``(B, K)`` per-column returns in reward units."""
    values: torch.Tensor | None = None
    """``(B, K)`` critic values at collection time in reward units; needed only for value-loss clipping."""
    critic_obs: torch.Tensor | None = None
    """``(B, critic_obs_dim)`` critic observations if they differ from ``obs``."""
    actor_input: torch.Tensor | None = None
    """``(B, obs_dim)`` ``obs`` already passed through the actor's ``normalise`` (then it is not done again)."""
    critic_input: torch.Tensor | None = None
    """The critic's observations already passed through its ``normalise``; the same tensor object as
    ``actor_input`` when both networks take the same input."""
    interior: torch.Tensor | None = None
    """``(S,)`` flat indices of the samples whose previous and next steps (``b - env_stride``,
    ``b + env_stride``) are in the same episode (:func:`pushstep.learn.smoothness.interior_steps`)."""
    env_stride: int = 0
    """Number of envs ``N``: sample ``b``'s next step is ``b + N``."""
    first_steps: torch.Tensor | None = None
    """``(S,)`` flat indices of the samples from a sagittal push's onset to the agent's first one-foot step (for
    ``PPOConfig.first_step_bc_weight``)."""
    noise_scale: torch.Tensor | None = None
    """``(B,)`` multiplier of the exploration noise that each action was sampled with (``EnvConfig.quiet_onset_scale``;
    None: 1); ``logp`` and the surrogate's log-probabilities are those of the scaled distribution
    (:func:`pushstep.learn.exploration_noise.behaviour_log_prob`)."""
    noise_mirror: SignedPermutation | None = None
    """The action mirror when ``noise_scale`` scaled only the noise's left-right antisymmetric part
    (``EnvConfig.quiet_onset_antisymmetric``); None: all of it."""


class PPOUpdater:
    """Clipped-surrogate PPO with one value head per reward term.

    Advantages are standardised per column and combined with ``reward_weights`` once per batch. The
    observation normalisers of actor and critic are left to the caller; with ``normalize_returns`` the
    updater owns the critic's return statistics and updates them at the start of every :meth:`update`.

    Construction calls ``torch.set_flush_denormal(True)`` (process-wide): tiny weights and Adam moments
    otherwise become denormal floats, which make CPU matrix products many times slower.
    """

    def __init__(
        self,
        actor: GaussianPolicy,
        critic: MultiCritic,
        reward_weights: Sequence[float],
        config: PPOConfig | None = None,
        obs_mirror: SignedPermutation | None = None,
    ) -> None:
        torch.set_flush_denormal(True)
        self.config = config or PPOConfig()
        if self.config.smoothness_weight < 0:
            raise ValueError(f"ppo.smoothness_weight must be >= 0, got {self.config.smoothness_weight!r}")
        if not (self.config.smoothness_still_speed >= 0 and math.isfinite(self.config.smoothness_still_speed)):
            raise ValueError(f"ppo.smoothness_still_speed must be >= 0, got {self.config.smoothness_still_speed!r}")
        if not (self.config.first_step_bc_weight >= 0 and math.isfinite(self.config.first_step_bc_weight)):
            raise ValueError(f"ppo.first_step_bc_weight must be >= 0, got {self.config.first_step_bc_weight!r}")
        if self.config.symmetry_weight > 0 and obs_mirror is None:
            raise ValueError("ppo.symmetry_weight > 0 needs the observation mirror")
        self.obs_mirror = obs_mirror
        self.actor = actor
        self.critic = critic
        self.reward_weights = torch.as_tensor(reward_weights, dtype=torch.float32)
        if self.reward_weights.shape != (critic.num_heads,):
            raise ValueError(f"need one reward weight per critic head ({critic.num_heads})")
        self.actor_params = [p for p in actor.parameters() if p.requires_grad]
        self.actor_optimizer = adam(self.actor_params, self.config.actor_lr)
        self.critic_optimizer = adam(critic.parameters(), self.config.critic_lr)

    @property
    def actor_lr(self) -> float:
        """Current actor learning rate."""
        return float(self.actor_optimizer.param_groups[0]["lr"])

    def _set_actor_lr(self, lr: float) -> None:
        lr = min(max(lr, self.config.actor_lr_min), self.config.actor_lr_max)
        for group in self.actor_optimizer.param_groups:
            group["lr"] = lr

    def value_denorm(self, normalised_values: torch.Tensor) -> torch.Tensor:
        """Map the critic's normalised outputs ``(..., K)`` to reward units."""
        return self.critic.value_denorm(normalised_values)

    def advantages(
        self,
        rewards: torch.Tensor,
        values: torch.Tensor,
        dones: torch.Tensor,
        timeouts: torch.Tensor,
        next_values_at_timeout: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """:func:`gae` with this config's gamma and lambda."""
        return gae(rewards, values, dones, timeouts, self.config.gamma, self.config.lam, next_values_at_timeout)

    def _adapt_actor_lr(self, kl: float) -> None:
        target = self.config.target_kl
        if target is None:
            return
        if kl > 2.0 * target:
            self._set_actor_lr(self.actor_lr * 0.5)
        elif kl < 0.5 * target:
            self._set_actor_lr(self.actor_lr * 1.5)

    def update(self, batch: PPOBatch) -> dict[str, float]:
        """Run ``epochs`` passes of minibatch updates on ``batch``.

        Returns:
            means over all minibatches of ``policy_loss``, ``entropy``, ``approx_kl`` (k3 estimator),
            ``clip_fraction``, ``value_loss`` (sum over heads) and ``value_loss_{k}`` per head (in normalised
            units when returns are normalised), plus ``actor_lr`` after adaptation.
        """
        cfg = self.config
        critic_obs = batch.obs if batch.critic_obs is None else batch.critic_obs
        if cfg.normalize_returns:
            self.critic.update_return_stats(batch.returns)
        norm = self.critic.return_norm
        target_values = norm(batch.returns)
        old_values = norm(batch.values) if batch.values is not None else None
        if cfg.clip_value_loss and old_values is None:
            raise ValueError("clip_value_loss needs batch.values")
        advantages = combine_advantages(batch.advantages, self.reward_weights)
        old_logp = batch.logp.detach()

        # The normalisers do not change during the update: normalise the batch once, not for every minibatch,
        # and cast it once to the dtype the first layers multiply in (bfloat16 halves the minibatch gathers).
        with torch.no_grad():
            actor_input = self.actor.normalise(batch.obs) if batch.actor_input is None else batch.actor_input
            if batch.critic_input is not None:
                critic_input = batch.critic_input
                shared_input = critic_input is actor_input
            else:
                critic_input = self.critic.normalise(critic_obs)
                shared_input = actor_input.shape == critic_input.shape and torch.equal(actor_input, critic_input)
            actor_input = actor_input.to(self.actor.input_dtype)
            critic_input = critic_input.to(self.critic.input_dtype)
            shared_input = shared_input and actor_input.dtype == critic_input.dtype
        num_samples = batch.obs.shape[0]
        imitated = None
        if cfg.first_step_bc_weight > 0 and batch.first_steps is not None and len(batch.first_steps) > 0:
            better = batch.first_steps[advantages[batch.first_steps] > 0]
            if len(better) > 0:
                imitated = (actor_input[better], batch.actions[better])
        smoothing = cfg.smoothness_weight > 0 and batch.interior is not None and len(batch.interior) > 0
        totals: dict[str, float] = {}
        num_minibatches = 0
        for _ in range(cfg.epochs):
            epoch_kl, epoch_minibatches = 0.0, 0
            for index in torch.randperm(num_samples).split(cfg.minibatch_size):
                actor_minibatch = actor_input[index]
                smooth_input = None
                if smoothing:
                    centre = batch.interior[torch.randint(len(batch.interior), (cfg.smoothness_samples,))]
                    stride = batch.env_stride
                    smooth_input = actor_input[torch.cat([centre - stride, centre, centre + stride])]
                stats = self._minibatch_step(
                    actor_minibatch,
                    batch.actions[index],
                    old_logp[index],
                    advantages[index],
                    actor_minibatch if shared_input else critic_input[index],
                    target_values[index],
                    None if old_values is None else old_values[index],
                    batch.obs[index[: cfg.symmetry_samples]] if cfg.symmetry_weight > 0 else None,
                    smooth_input,
                    imitated,
                    None if batch.noise_scale is None else batch.noise_scale[index],
                    batch.noise_mirror,
                )
                for key, value in stats.items():
                    totals[key] = totals.get(key, 0.0) + value
                epoch_kl += stats["approx_kl"]
                epoch_minibatches += 1
                num_minibatches += 1
            self._adapt_actor_lr(epoch_kl / epoch_minibatches)
        result = {key: value / num_minibatches for key, value in totals.items()}
        result["actor_lr"] = self.actor_lr
        return result

    def _minibatch_step(
        self,
        actor_input: torch.Tensor,
        actions: torch.Tensor,
        old_logp: torch.Tensor,
        advantages: torch.Tensor,
        critic_input: torch.Tensor,
        target_values: torch.Tensor,
        old_values: torch.Tensor | None,
        symmetry_obs: torch.Tensor | None,
        smooth_input: torch.Tensor | None = None,
        imitated: tuple[torch.Tensor, torch.Tensor] | None = None,
        noise_scale: torch.Tensor | None = None,
        noise_mirror: SignedPermutation | None = None,
    ) -> dict[str, float]:
        """One gradient step of actor and critic on normalised inputs; ``symmetry_obs``: the raw observations
        of the first ``symmetry_samples`` samples (for the mirror, which acts on raw features);
        ``smooth_input``: normalised inputs of previous, centre and next steps, concatenated in that order;
        ``imitated``: normalised inputs and actions for ``first_step_bc_weight``; ``noise_scale``: the samples'
        noise multipliers (:attr:`PPOBatch.noise_scale`, :attr:`PPOBatch.noise_mirror`)."""
        cfg = self.config
        dist = self.actor.distribution_normalised(actor_input)
        logp = behaviour_log_prob(dist, actions, noise_scale, noise_mirror)
        log_ratio = logp - old_logp
        ratio = log_ratio.exp()
        surrogate = torch.min(ratio * advantages, ratio.clamp(1.0 - cfg.clip_ratio, 1.0 + cfg.clip_ratio) * advantages)
        entropy = dist.entropy().sum(-1).mean()
        policy_loss = -surrogate.mean()
        actor_loss = policy_loss - cfg.entropy_coef * entropy
        symmetry = None
        if cfg.symmetry_weight > 0:
            assert symmetry_obs is not None
            symmetry = symmetry_loss(self.actor, symmetry_obs, self.obs_mirror, mean=dist.mean[: len(symmetry_obs)])
            actor_loss = actor_loss + cfg.symmetry_weight * symmetry
        smoothness = None
        if smooth_input is not None:
            smoothness = second_difference_loss(*self.actor.distribution_normalised(smooth_input).mean.chunk(3))
            actor_loss = actor_loss + cfg.smoothness_weight * smoothness
        cloning = None
        if imitated is not None:
            cloning = own_action_loss(self.actor.distribution_normalised(imitated[0]), imitated[1])
            actor_loss = actor_loss + cfg.first_step_bc_weight * cloning
        self.actor_optimizer.zero_grad(set_to_none=True)
        actor_loss.backward()
        nn.utils.clip_grad_norm_(self.actor_params, cfg.max_grad_norm)
        self.actor_optimizer.step()

        predicted = self.critic.forward_normalised(critic_input)
        squared_error = (predicted - target_values).square()
        if cfg.clip_value_loss:
            assert old_values is not None
            clipped = old_values + (predicted - old_values).clamp(-cfg.clip_ratio, cfg.clip_ratio)
            squared_error = torch.max(squared_error, (clipped - target_values).square())
        value_loss_per_head = squared_error.mean(dim=0)
        value_loss = value_loss_per_head.sum()
        self.critic_optimizer.zero_grad(set_to_none=True)
        value_loss.backward()
        nn.utils.clip_grad_norm_(self.critic.parameters(), cfg.max_grad_norm)
        self.critic_optimizer.step()

        with torch.no_grad():
            approx_kl = ((ratio - 1.0) - log_ratio).mean().item()
            clip_fraction = ((ratio - 1.0).abs() > cfg.clip_ratio).float().mean().item()
        stats = {
            "policy_loss": policy_loss.item(),
            "entropy": entropy.item(),
            "approx_kl": approx_kl,
            "clip_fraction": clip_fraction,
            "value_loss": value_loss.item(),
        }
        if symmetry is not None:
            stats["symmetry_loss"] = symmetry.item()
        if smoothness is not None:
            stats["smoothness_loss"] = smoothness.item()
        if cloning is not None:
            stats["first_step_bc_loss"] = cloning.item()
        for head, head_loss in enumerate(value_loss_per_head.tolist()):
            stats[f"value_loss_{head}"] = head_loss
        return stats
