"""When the capture point (Hof's XCoM) leaves the base of support after a push's onset, against the first lift-off.

python capture_timing.py POLICY ANGLE [SEEDS...]: forces 60 / 105 / 150 / 195 N, 4 trials each per seed (the
Table-1 protocol's onset 1.0 s and duration 1.0 s), mean actions. Per force: median time from the onset to the
first control step with the XCoM outside the convex hull of the soles in contact (exit), to the first lift-off,
their difference (lift-off minus exit: negative = the foot left before the capture point did), the largest
distance the XCoM got outside the two-foot support before the first lift-off, and success.
"""
import sys

import numpy as np
import torch

from pushstep.experiments.pretrain_eval import load_policy
from pushstep.learn.inference import FrozenActor
from pushstep.learn.trials import run_trials
from pushstep.physics.measures import distance_outside_hull, extrapolated_com

torch.set_num_threads(1)
actor, cfg, _ = load_policy(sys.argv[1])
angle = float(sys.argv[2])
seeds = [int(s) for s in sys.argv[3:]] or [41, 43]
frozen = FrozenActor(actor)
forces = np.repeat([60.0, 105.0, 150.0, 195.0], 4)
rows = []
for seed in seeds:
    n = len(forces)
    log = {"t": 0, "prev": None, "exit": np.full(n, np.nan), "lift": np.full(n, np.nan), "out": np.zeros(n)}

    def watch(env):
        log["t"] += 1
        s = env.state
        t = log["t"] / cfg.control_hz - 1.0
        contact = s["foot_contact"]
        xcom = extrapolated_com(s["com"], s["com_vel"])
        mask = np.repeat(contact, 4, axis=1)
        d = distance_outside_hull(xcom, s["sole_corners"][..., :2].reshape(len(xcom), 8, 2), mask)
        if t >= 0:
            first = np.isnan(log["exit"]) & (d > 0) & np.isfinite(d)
            log["exit"][first] = t
            if log["prev"] is not None:
                lifted = (log["prev"] & ~contact).any(axis=1)
                log["lift"][np.isnan(log["lift"]) & lifted] = t
            before = np.isnan(log["lift"]) & contact.all(axis=1)
            log["out"] = np.where(before, np.maximum(log["out"], np.where(np.isfinite(d), d, 0)), log["out"])
        log["prev"] = contact.copy()

    res = run_trials(lambda obs: frozen.mean_and_std(torch.from_numpy(obs))[0].numpy(), np.full(n, angle),
                     forces, np.ones(n), cfg, seed=seed, on_step=watch)
    rows.append((res.success, log["exit"], log["lift"], log["out"]))
success, exit_s, lift_s, out = (np.concatenate(c).reshape(-1, 4, 4).transpose(1, 0, 2).reshape(4, -1)
                                for c in zip(*[(r[0], r[1], r[2], r[3]) for r in rows]))
for k, f in enumerate([60, 105, 150, 195]):
    print(f"{sys.argv[1]} {angle:g} deg {f} N: exit {np.nanmedian(exit_s[k]):.2f} s, lift-off "
          f"{np.nanmedian(lift_s[k]):.2f} s, lift-off - exit {np.nanmedian(lift_s[k] - exit_s[k]):+.2f} s, XCoM out "
          f"before the lift-off {np.median(out[k]) * 100:.1f} cm, success {success[k].mean():.2f}", flush=True)
