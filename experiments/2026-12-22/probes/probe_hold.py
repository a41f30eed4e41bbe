# Is a constant command a steady hold? precise3 on its task; the first time the fingertip is inside a target, the
# command is frozen (relative control: action 0 holds every activation) for 1 s; how far does the fingertip drift?
#     .venv/bin/python experiments/2026-12-22/probes/probe_hold.py experiments/2026-12-21/precise3 8888
import sys

import numpy as np
from common import mean_action, user_on_reachable_targets

u, env = user_on_reachable_targets(sys.argv[1])
obs, _ = env.reset(seed=int(sys.argv[2]))
drifts = []
base = env.unwrapped if hasattr(env, "unwrapped") else env
for t in range(3000):
    mu = mean_action(u, obs)
    obs, r, term, trunc, info = env.step(np.clip(mu, -1, 1))
    if info["inside_target"] and len(drifts) < 12 and t % 7 == 0:
        start = obs["proprioception"][41:44].copy()
        path = []
        for _ in range(20):  # 1 s at 20 Hz with the activations held
            obs, r, term, trunc, info = env.step(np.zeros_like(mu))
            path.append(np.linalg.norm(obs["proprioception"][41:44] - start))
        drifts.append((path[3], path[9], path[19]))
    if term or trunc:
        obs, _ = env.reset()
d = np.array(drifts) * 100
print(
    "holds:", len(d), "drift cm after 0.2/0.5/1.0 s: median", np.round(np.median(d, 0), 2), "max", np.round(d.max(0), 2)
)
