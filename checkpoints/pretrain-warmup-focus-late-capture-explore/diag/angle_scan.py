import sys, numpy as np, torch
torch.set_num_threads(2)
from pushstep.experiments.pretrain_eval import load_policy, deterministic
from pushstep.learn.trials import run_trials
actor, cfg, _ = load_policy(sys.argv[1])
pol = deterministic(actor)
angles = [float(a) for a in sys.argv[2].split(",")]
forces = [105., 150., 195.]
reps = 4
A, F = np.meshgrid(angles, forces, indexing="ij")
A = np.repeat(A.ravel(), reps); F = np.repeat(F.ravel(), reps)
r = run_trials(pol, A, F, np.ones(len(A)), cfg, seed=int(sys.argv[3]) if len(sys.argv) > 3 else 41, noise=True)
s = r.success.reshape(len(angles), len(forces), reps).mean(axis=2)
for i, a in enumerate(angles):
    print(f"{a:6.1f} deg: " + "  ".join(f"{f:.0f}N {s[i,j]:.2f}" for j, f in enumerate(forces)))
