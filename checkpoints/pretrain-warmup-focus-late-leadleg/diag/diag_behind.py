import sys, numpy as np, torch
torch.set_num_threads(2)
from pushstep.experiments.pretrain_eval import load_policy, deterministic
from pushstep.learn.trials import run_trials
actor, cfg, _ = load_policy(sys.argv[1])
det = deterministic(actor)
rec = []
def on_step(env):
    s = env.state
    rec.append((s["sole_centres"].copy(), s["foot_contact"].copy()))
forces = np.array([60., 105., 150.])
r = run_trials(det, np.zeros(3), forces, np.ones(3), cfg, seed=41, noise=True, retire_fallen=False, on_step=on_step)
print("succ", r.success, "fall", r.fall_step / 30, "liftoffs", r.lift_offs)
for t in range(24, 90, 3):
    line = f"{(t+1)/30:4.2f}"
    for i in range(3):
        sc, fc = rec[t]
        line += f" | com {r.com[t,i,0]:+.2f} v {r.com_velocity[t,i,0]:+.2f} L {sc[i,0,0]-0:+.2f}{'*' if fc[i,0] else ' '} R {sc[i,1,0]:+.2f}{'*' if fc[i,1] else ' '}"
    print(line)
