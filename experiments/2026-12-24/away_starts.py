"""How a pointing user does when its episodes start away from rest: success per target of the episode (the first
trial starts in the drawn posture, the later ones where the hand ended), deterministic, at the user's own rate.

    .venv/bin/python experiments/2026-12-24/away_starts.py USER SHARE [--episodes 40] [--seed 10000]

SHARE of the episodes start in a posture drawn as absolute_extension.toml's ``[training.start_posture]`` draws
them (the plane of elevation -90 to 90 degrees, elevation 0-70, rotation -30 to 60, elbow 0-120); SHARE 0 starts
every episode at rest, as evaluations do. Prints {target index: (success, trials)}.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np
import torch

from sim.config import StartPostureSettings
from sim.distillation import teacher_action
from sim.training import make_env
from sim.user import load_user


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("user")
    parser.add_argument("share", type=float)
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--seed", type=int, default=10_000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    user = load_user(args.user)
    posture = StartPostureSettings(share=args.share, elv_angle_deg=(-90, 90), shoulder_elv_deg=(0, 70),
                                   shoulder_rot_deg=(-30, 60), elbow_flexion_deg=(0, 120))  # fmt: skip
    config = dataclasses.replace(user.config, training=dataclasses.replace(user.config.training, start_posture=posture))
    env = make_env(config, training=True)
    hits: dict[int, list[bool]] = {}
    for episode in range(args.episodes):
        obs, _ = env.reset(seed=args.seed + episode)
        done = False
        while not done:
            action = teacher_action(user, {key: value[None] for key, value in obs.items()})[0]
            obs, _, terminated, truncated, info = env.step(action)
            if info["hit"] or info["timeout"]:
                hits.setdefault(int(info["target_index"]), []).append(bool(info["hit"]))
            done = terminated or truncated
    print(json.dumps({index: (round(float(np.mean(v)), 3), len(v)) for index, v in sorted(hits.items())}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
