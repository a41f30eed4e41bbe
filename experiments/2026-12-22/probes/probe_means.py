# precise3's mean actions on its own task (targets within 0.65 m), 2,000 deterministic steps from seed 8888: the share
# beyond [-1, 1] and beyond it by more than three noise deviations, overall, per muscle and within 3 cm of the target.
#     .venv/bin/python experiments/2026-12-22/probes/probe_means.py experiments/2026-12-21/precise3
import sys

import numpy as np
from common import mean_action, user_on_reachable_targets

u, env = user_on_reachable_targets(sys.argv[1])
obs, _ = env.reset(seed=8888)
mus, dists = [], []
for _ in range(2000):
    mu = mean_action(u, obs)
    mus.append(mu)
    obs, r, term, trunc, info = env.step(np.clip(mu, -1, 1))
    dists.append(info.get("distance_to_target_m", np.nan))
    if term or trunc:
        obs, _ = env.reset()
mus = np.array(mus)
d = np.array(dists)
std = np.exp(u.policy.policy.log_std.detach().numpy())
print("std mean", std.mean(), "min", std.min(), "max", std.max())
print(
    "frac |mu|>1:",
    (np.abs(mus) > 1).mean(),
    " >1+3std:",
    (np.abs(mus) > 1 + 3 * std).mean(),
    " >2:",
    (np.abs(mus) > 2).mean(),
)
print("per-muscle frac |mu|>1+3std:", np.round((np.abs(mus) > 1 + 3 * std).mean(0), 2))
print("median |mu| per muscle:", np.round(np.median(np.abs(mus), 0), 2))
near = d < 0.03
print("near frac |mu|>1+3std:", (np.abs(mus[near]) > 1 + 3 * std).mean(), "n near", near.sum())
