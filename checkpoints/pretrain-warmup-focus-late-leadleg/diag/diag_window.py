"""Table-1 success at one direction (seeds 41, 43; 60 / 105 / 150 / 195 N, 4 trials each) with the policy's own
exploration noise added to its mean action in a window of control steps (the onset is step 30).
python diag_window.py POLICY [ANGLE [CONDITION ...]]: all conditions below unless some are named."""
import sys, numpy as np, torch
torch.set_num_threads(1)
from pushstep.experiments.pretrain_eval import load_policy
from pushstep.learn.inference import FrozenActor
from pushstep.learn.trials import run_trials
actor, cfg, _ = load_policy(sys.argv[1])
ang = float(sys.argv[2]) if len(sys.argv) > 2 else 180.0
fr = FrozenActor(actor)
def make(window, scale=1.0):
    g = torch.Generator().manual_seed(0); t = [0]
    def pol(obs):
        m, s = fr.mean_and_std(torch.from_numpy(obs)); k = t[0]; t[0] += 1
        if window[0] <= k < window[1]:
            m = m + scale * s * torch.randn(m.shape, generator=g)
        return m.numpy()
    return pol
forces = np.repeat([60., 105., 150., 195.], 4)
conds = {"det": ((0, 0), 1), "stoch": ((0, 999), 1), "noise_onset_0.5s": ((30, 45), 1), "noise_before_onset": ((0, 30), 1),
         "noise_after_0.5s": ((45, 999), 1), "stoch_x0.3": ((0, 999), 0.3)}
if len(sys.argv) > 3:
    unknown = [name for name in sys.argv[3:] if name not in conds]
    if unknown:
        sys.exit(f"unknown condition(s) {unknown}; choose from {list(conds)}")
    conds = {name: conds[name] for name in sys.argv[3:]}
for name, (w, sc) in conds.items():
    out = []
    for seed in (41, 43):
        r = run_trials(make(w, sc), np.full(len(forces), ang), forces, np.ones(len(forces)), cfg, seed=seed, noise=True)
        out.append(r.success.reshape(4, 4).mean(1))
    print(ang, name, np.mean(out, 0).round(2).tolist(), round(float(np.mean(out)), 3), flush=True)
