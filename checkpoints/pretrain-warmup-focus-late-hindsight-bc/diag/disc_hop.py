"""python disc_hop.py ANGLE RUN_DIR...: imitation reward (each run's discriminator, from RUN_DIR/checkpoint.pt and
RUN_DIR/config.toml; the mean over its ensemble, in [-1, 1]) of the shipped policy's and the 3 h hindsight-cloning
policy's Table-1 trials at ANGLE (mean actions, start noise, 60/105/150/195 N x 4, seed 41), averaged over the
agents (fallen ones included) before the onset (0.5-1.0 s) and 0-0.5 / 0.5-1.0 / 1.0-1.5 s after it."""
import sys
import numpy as np, torch
from pushstep.experiments.pretrain_eval import load_policy
from pushstep.learn.discriminator import Discriminator
from pushstep.learn.envs import DISC_FRAMES
from pushstep.learn.inference import FrozenActor
from pushstep.learn.train_config import load_config
from pushstep.learn.trials import run_trials
torch.set_num_threads(1)
angle = float(sys.argv[1])
discs = {}
for run in sys.argv[2:]:
    cfg = load_config(f"{run}/config.toml")
    state = torch.load(f"{run}/checkpoint.pt", map_location="cpu", weights_only=False)["disc"]
    disc = None
    for dim in range(1, 400):  # the window's feature size, found by the state dict that fits
        try:
            d = Discriminator(dim, DISC_FRAMES, cfg.disc); d.load_state_dict(state); disc = d; break
        except Exception:
            continue
    disc.eval(); discs[run.rstrip("/").split("/")[-1]] = disc
forces = np.repeat([60.0, 105.0, 150.0, 195.0], 4)
for name, path in [("shipped", "policies/pretrain.pt"), ("3h hindsight-bc", "checkpoints/pretrain-warmup-focus-late-hindsight-bc/policy.pt")]:
    actor, env_cfg, _ = load_policy(path)
    frozen = FrozenActor(actor)
    log = []
    def watch(env):
        log.append((env.disc_windows().copy(), env.state["head_height"].copy() if "head_height" in env.state else None))
    res = run_trials(lambda o: frozen.mean_and_std(torch.from_numpy(o))[0].numpy(), np.full(16, angle), forces,
                     np.ones(16), env_cfg, seed=41, noise=True, on_step=watch)
    wins = np.stack([w for w, _ in log])  # (T, N, 5, F)
    hz = env_cfg.control_hz
    for dname, disc in discs.items():
        r = disc.reward(torch.from_numpy(wins.reshape((-1,) + wins.shape[2:]).astype(np.float32))).numpy().reshape(wins.shape[:2])
        spans = {"before": (0.5, 1.0), "0-0.5 s": (1.0, 1.5), "0.5-1 s": (1.5, 2.0), "1-1.5 s": (2.0, 2.5)}
        parts = []
        for label, (a, b) in spans.items():
            seg = r[int(a * hz):int(b * hz)]
            parts.append(f"{label} {seg.mean():+.2f}")
        print(f"{name:16s} success {res.success.mean():.2f} | disc of {dname}: " + ", ".join(parts), flush=True)
