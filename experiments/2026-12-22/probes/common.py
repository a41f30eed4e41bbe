"""What the probes share: a user on its own task with targets within 0.65 m of the shoulder, and its mean action."""

import numpy as np
import torch

from sim.training import make_env
from sim.user import User, load_user


def user_on_reachable_targets(folder: str) -> tuple[User, object]:
    user = load_user(folder)
    return user, make_env(user.config, task_params={**user.config.task_params, "max_reach_m": 0.65})


def mean_action(user: User, obs: dict) -> np.ndarray:
    """The policy's mean action (before clipping) for one raw observation."""
    normalized = user.normalization.normalize_obs(obs)
    with torch.no_grad():
        tensors = user.policy.policy.obs_to_tensor(normalized)[0]
        return user.policy.policy.get_distribution(tensors).distribution.mean.numpy()[0]
