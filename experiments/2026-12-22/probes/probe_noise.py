# precise3 on its own task (reachable targets): success with its mean actions, with its training noise, and with
# the noise after the means are moved to where the env's clip begins (what bound_mean_actions aims at).
#     .venv/bin/python experiments/2026-12-22/probes/probe_noise.py experiments/2026-12-21/precise3 mean|noise|project
import sys

import numpy as np
from common import mean_action, user_on_reachable_targets

u, env = user_on_reachable_targets(sys.argv[1])
mode = sys.argv[2]
sigma = float(sys.argv[3]) if len(sys.argv) > 3 else 0.0498
rng = np.random.default_rng(0)
obs, _ = env.reset(seed=8888)
hits = trials = 0
for _ in range(4000):
    mu = mean_action(u, obs)
    act = (obs["proprioception"][15:41] + 1) / 2
    if mode == "project":
        mu = np.clip(mu, np.maximum(-1, -act), np.minimum(1, 1 - act))
    a = mu if mode == "mean" else mu + sigma * rng.standard_normal(mu.shape)
    obs, r, term, trunc, info = env.step(np.clip(a, -1, 1))
    if info.get("hit") or info.get("timeout"):
        trials += 1
        hits += bool(info.get("hit"))
    if term or trunc:
        obs, _ = env.reset()
print(mode, sigma, f"{hits}/{trials} = {hits / max(trials, 1):.3f}")
