# One to five rollouts of precise3 inside a PPO (plain) or a BoundedPPO (bounded) on pointing_small_near_bounded.toml's
# task: on the last rollout's states, the mean excess beyond the clip, and how far the clipped excitation commands
# and the values moved from precise3's.
#     .venv/bin/python experiments/2026-12-22/probes/probe_pull.py plain|bounded 5
import dataclasses
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

from sim.config import load_config
from sim.distillation import mean_action
from sim.start_user import resolve_start_user
from sim.training import _wrap, make_model, make_vec_env
from sim.transfer import initialise_from

torch.set_num_threads(1)
cfg = load_config(Path("experiments/2026-12-22/pointing_small_near_bounded.toml"))
if sys.argv[1] == "plain":
    cfg = dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, bound_mean_actions=False))


def build():
    env = _wrap(make_vec_env(cfg, threads=1), cfg)
    m = make_model(cfg, env, Path(tempfile.mkdtemp()))

    initialise_from(
        m,
        env,
        cfg.training.init_from,
        cfg.training.init_partial,
        resolve_start_user(cfg.training.init_from, None),
        task=cfg.task,
    )
    return m


model, ref = build(), build()
model.learn(2048 * int(sys.argv[2]))
obs = {k: v.copy() for k, v in model.rollout_buffer.observations.items()}
raw = model.get_vec_normalize_env().unnormalize_obs(obs)
act = (raw["proprioception"][:, 15:41] + 1) / 2
lo, hi = np.maximum(-1, -act), np.minimum(1, 1 - act)


def excitation(m):
    mu = mean_action(m, obs).numpy()
    return np.clip(act + np.clip(mu, -1, 1), 0, 1), float((np.maximum(mu - hi, 0) + np.maximum(lo - mu, 0)).mean())


e1, x1 = excitation(model)
e0, x0 = excitation(ref)
with torch.no_grad():
    v1 = model.policy.predict_values(model.policy.obs_to_tensor(obs)[0]).numpy()
    v0 = ref.policy.predict_values(ref.policy.obs_to_tensor(obs)[0]).numpy()
print(
    sys.argv[1:],
    "excess",
    round(x0, 3),
    "->",
    round(x1, 3),
    "| mean |d excitation|",
    round(float(np.abs(e1 - e0).mean()), 4),
    "max",
    round(float(np.abs(e1 - e0).max()), 3),
    "| mean |d value|",
    round(float(np.abs(v1 - v0).mean()), 4),
)
