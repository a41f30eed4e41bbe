"""Where each trial of a pointing user ends, on its own task from rest: hit or not, the target (forward, left, up
of the shoulder, m), the fingertip's offset from the target's centre at the hit or the timeout (cm) and the
five joints (degrees), deterministic, at the user's own rate (session 23: the desk panel's nearest row).

    .venv/bin/python experiments/2026-12-24/trial_postures.py USER [--episodes 10] [--seed 20000] [--training-starts]

``--training-starts``: the episodes start as the user's training started them (its ``[training.start_posture]``)
instead of at rest.

Prints one JSON line per trial and a last line with the hits and trials.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from sim.body import INDEPENDENT_JOINTS, landmarks
from sim.distillation import teacher_action
from sim.training import make_env
from sim.user import load_user


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("user")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=20_000)
    parser.add_argument("--training-starts", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    user = load_user(args.user)
    env = make_env(user.config, training=args.training_starts)
    model, shoulder = env.model, landmarks().shoulder
    joints = {name: int(model.joint(f"user/{name}_r").qposadr[0]) for name in INDEPENDENT_JOINTS}
    hits = trials = 0
    for episode in range(args.episodes):
        obs, _ = env.reset(seed=args.seed + episode)
        done = False
        while not done:
            target, radius = env.task.target_position - shoulder, env.task.target_radius_m
            action = teacher_action(user, {key: value[None] for key, value in obs.items()})[0]
            obs, _, terminated, truncated, info = env.step(action)
            if info["hit"] or info["timeout"]:
                state = env.physics.state
                offset = state.site_xpos[env._fingertip] - shoulder - target
                angles = {name: round(float(np.degrees(state.qpos[address])), 1) for name, address in joints.items()}
                trial = {
                    "hit": bool(info["hit"]),
                    "radius_cm": round(radius * 100, 2),
                    "target_m": [round(float(x), 3) for x in target],
                    "offset_cm": [round(float(x) * 100, 1) for x in offset],
                    "joints_deg": angles,
                }
                print(json.dumps(trial))
                hits, trials = hits + bool(info["hit"]), trials + 1
            done = terminated or truncated
    print(json.dumps({"hits": hits, "trials": trials}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
