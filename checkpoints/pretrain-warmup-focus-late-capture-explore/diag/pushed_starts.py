"""Survival of episodes started from reference-clip frames under a push, the push continuing for the rest of it
(EnvConfig.reference_pushed_share 1), mean actions of a policy, 3 s, by push direction.

    .venv/bin/python checkpoints/pretrain-warmup-focus-late-capture-explore/diag/pushed_starts.py POLICY [SEED] [BATCHES]

Each batch is 64 starts drawn uniformly from the packaged dataset's frames under a push (13% of its frames).
"""
import dataclasses
import sys

import numpy as np
import torch

from pushstep.experiments.pretrain_eval import load_policy
from pushstep.learn.envs import PushRecoveryEnv
from pushstep.learn.inference import FrozenActor
from pushstep.learn.reference_states import clip_states
from pushstep.motion.synth import load_dataset

torch.set_num_threads(1)
actor, env_cfg, _ = load_policy(sys.argv[1])
seed = int(sys.argv[2]) if len(sys.argv) > 2 else 0
batches = int(sys.argv[3]) if len(sys.argv) > 3 else 3
ref = clip_states(load_dataset(), keep_pushed=True)
cfg = dataclasses.replace(env_cfg, n_envs=64, n_scenes=1, reference_start_probability=1.0, reference_pushed_share=1.0,
                          heading_limit_deg=0.0, curriculum_episodes=2**62)
env = PushRecoveryEnv(cfg, seed=seed, reference=ref, auto_reset=False)
frozen = FrozenActor(actor)
angles, forces, lefts, falls = [], [], [], []
for _ in range(batches):
    obs = env.reset()
    pushes = env.parts[0].sim.pushes
    angles.append(np.round(pushes.angle_deg % 360.0) % 360.0)
    forces.append(pushes.force_N.copy())
    lefts.append(pushes.duration_s.copy())
    fell = np.zeros(env.n, bool)
    for _ in range(int(3.0 * cfg.control_hz)):
        mean, _ = frozen.mean_and_std(torch.from_numpy(obs))
        obs, _, _, _, info = env.step(mean.numpy())
        fell |= info["fallen"]
    falls.append(fell)
env.close()
angle, force, left, fell = (np.concatenate(x) for x in (angles, forces, lefts, falls))
print(f"{sys.argv[1]}: survived {1 - fell.mean():.2f} of {len(fell)} starts under a push (seed {seed}, 3 s)")
for a in np.unique(angle):
    m = angle == a
    print(f"  {a:5.0f} deg: {m.sum():3d} starts, survived {1 - fell[m].mean():.2f}, mean force {force[m].mean():.0f} N, "
          f"push left {left[m].mean():.2f} s")
