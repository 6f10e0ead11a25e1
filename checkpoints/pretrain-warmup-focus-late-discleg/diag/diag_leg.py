"""Which leg steps first after the push's onset, against the preferred leg, with the policy's mean actions.

python diag_leg.py POLICY ANGLE [SEEDS...] (SAMPLED=1 in the environment: sampled actions, as in training;
START_NOISE=0: no joint noise at the start, so pose and push are exactly left-right symmetric): forces 60 / 105 / 150 / 195 N, 4 trials each per seed (the Table-1
protocol's onset 1.0 s and duration 1.0 s). Prints, per seed and over all: success, the share of trials whose first
lift-off after the onset is the preferred leg's foot (both feet lifting in the same control step counted apart),
and success among those that do, those that step with the other leg, and those that lift both.
"""
import os
import sys

import numpy as np
import torch

from pushstep.experiments.pretrain_eval import load_policy
from pushstep.learn.inference import FrozenActor
from pushstep.learn.trials import run_trials

torch.set_num_threads(1)
actor, cfg, _ = load_policy(sys.argv[1])
angle = float(sys.argv[2])
seeds = [int(s) for s in sys.argv[3:]] or [41, 43]
frozen = FrozenActor(actor)
SAMPLED = os.environ.get("SAMPLED") == "1"
START_NOISE = os.environ.get("START_NOISE", "1") != "0"
forces = np.repeat([60.0, 105.0, 150.0, 195.0], 4)
rows = []
for seed in seeds:
    log = {"t": 0, "prev": None, "first": np.full(len(forces), -1), "lift_s": np.full(len(forces), np.nan),
           "leg": None}

    def watch(env):
        log["t"] += 1
        now = env.state["foot_contact"].copy()
        if log["leg"] is None:
            log["leg"] = env.lead_leg.copy()
        if log["prev"] is not None and log["t"] / cfg.control_hz >= 1.0:
            lifted = log["prev"] & ~now
            for i in np.flatnonzero((log["first"] < 0) & lifted.any(axis=1)):
                log["first"][i] = 2 if lifted[i].all() else int(np.argmax(lifted[i]))  # 0 left, 1 right, 2 both
                log["lift_s"][i] = log["t"] / cfg.control_hz - 1.0
        log["prev"] = now

    noise = torch.Generator().manual_seed(seed)

    def act(obs):
        mean, std = frozen.mean_and_std(torch.from_numpy(obs))
        return (mean + std * torch.randn(mean.shape, generator=noise) if SAMPLED else mean).numpy()

    res = run_trials(act, np.full(len(forces), angle),
                     forces, np.ones(len(forces)), cfg, seed=seed, noise=START_NOISE, on_step=watch)
    preferred_foot = np.where(log["leg"] > 0, 0, 1)
    stepped = log["first"] >= 0
    match = stepped & (log["first"] == preferred_foot)
    both = log["first"] == 2
    rows.append((res.success, stepped, match, both, log["lift_s"]))
    print(f"seed {seed} angle {angle:g}: success {res.success.mean():.2f}, stepped {stepped.mean():.2f}, "
          f"first step with the preferred leg {match.sum()}/{stepped.sum()}, both feet at once {both.sum()}, first lift-off "
          f"after the onset by force {np.nanmedian(log['lift_s'].reshape(4, 4), axis=1).round(2).tolist()} s; success by force "
          f"{res.success.reshape(4, 4).mean(1).round(2).tolist()}", flush=True)
success, stepped, match, both, lift_s = (np.concatenate(c) for c in zip(*rows))
other = stepped & ~match & ~both
print(f"all: success {success.mean():.3f}, median first lift-off {np.nanmedian(lift_s):.2f} s after the onset, first step with the preferred leg {match.sum()}/{stepped.sum()}, success "
      f"when it is {success[match].mean() if match.any() else float('nan'):.2f}, when it is not "
      f"{success[other].mean() if other.any() else float('nan'):.2f}, both feet at once {both.sum()} (success "
      f"{success[both].mean() if both.any() else float('nan'):.2f}), no step {success[~stepped].mean() if (~stepped).any() else float('nan'):.2f}")
