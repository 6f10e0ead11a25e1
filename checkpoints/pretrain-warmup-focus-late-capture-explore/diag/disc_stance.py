"""python disc_stance.py RUN_DIR ANGLE...: does the imitation reward pay more for standing on than for stepping?

RUN_DIR/policy.pt runs the Table-1 trials at each ANGLE (mean actions, start noise, 60/105/150/195 N x 4, seed 41);
RUN_DIR/checkpoint.pt's discriminator (its ensemble mean, r_imit in [-1, 1]) scores every control step's window.
The steps from the onset (1.0 s) to 0.6 s after it, before a fall, are split by the feet: both on the ground with
the capture point (XCoM) over the two-foot stance, both on the ground with it outside (a stance that cannot be held),
and a foot in the air. Prints the mean r_imit and the number of steps of each class. POLICY=path runs another
policy under the same discriminator."""
import os
import sys

import numpy as np
import torch

from pushstep.experiments.pretrain_eval import load_policy
from pushstep.learn.discriminator import Discriminator
from pushstep.learn.envs import DISC_FRAMES
from pushstep.learn.inference import FrozenActor
from pushstep.learn.train_config import load_config
from pushstep.learn.trials import run_trials
from pushstep.physics.measures import distance_outside_hull, extrapolated_com

torch.set_num_threads(1)
run, angles = sys.argv[1], [float(a) for a in sys.argv[2:]]
cfg = load_config(f"{run}/config.toml")
state = torch.load(f"{run}/checkpoint.pt", map_location="cpu", weights_only=False)["disc"]
disc = None
for dim in range(1, 400):  # the window's feature size: the one the state dict fits
    try:
        candidate = Discriminator(dim, DISC_FRAMES, cfg.disc)
        candidate.load_state_dict(state)
        disc = candidate
        break
    except Exception:
        continue
disc.eval()
actor, env_cfg, _ = load_policy(os.environ.get("POLICY", f"{run}/policy.pt"))
frozen = FrozenActor(actor)
forces = np.repeat([60.0, 105.0, 150.0, 195.0], 4)
hz, onset = env_cfg.control_hz, 1.0
for angle in angles:
    log = []

    def watch(env):
        n = len(env.state["foot_contact"])
        out = distance_outside_hull(extrapolated_com(env.state["com"], env.state["com_vel"]),
                                    env.state["sole_corners"][..., :2].reshape(n, 8, 2), np.ones((n, 8), bool))
        log.append((env.disc_windows().copy(), env.state["foot_contact"].all(axis=1).copy(), out))

    res = run_trials(lambda o: frozen.mean_and_std(torch.from_numpy(o))[0].numpy(), np.full(16, angle), forces,
                     np.ones(16), env_cfg, seed=41, noise=True, onset_s=onset, on_step=watch)
    wins = np.stack([w for w, _, _ in log])
    both_down = np.stack([b for _, b, _ in log])
    outside = np.stack([o for _, _, o in log]) > 0.0
    with torch.no_grad():
        r = disc.reward(torch.from_numpy(wins.reshape((-1,) + wins.shape[2:]).astype(np.float32))).numpy()
    r = r.reshape(wins.shape[:2])
    t = (np.arange(len(log)) + 1)[:, None] / hz
    fall = np.where(res.fall_step >= 0, res.fall_step, len(log))[None, :]
    window = (t > onset) & (t <= onset + 0.6) & (np.arange(len(log))[:, None] < fall)
    classes = {"both down, XCoM over them": window & both_down & ~outside,
               "both down, XCoM outside": window & both_down & outside,
               "a foot up": window & ~both_down}
    parts = [f"{k} {r[m].mean():+.2f} ({m.sum()})" if m.any() else f"{k} - (0)" for k, m in classes.items()]
    print(f"{angle:5.1f} deg, success {res.success.mean():.2f} | " + " | ".join(parts), flush=True)
