"""Starting a training from a trained user's weights (``training.init_from``).

:func:`initialise_from` copies the user's policy and observation statistics whole when the spaces and
the network match; with ``training.init_partial`` it reuses what carries over to another task.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

from sim.config import ConfigError
from sim.perception import TargetPerception
from sim.user import User, load_user

#: An observation whose running variance in the source user stayed below this was constant there
#: (e.g. the tracking target's radius): the source's weights on it never mattered.
CONSTANT_VARIANCE = 1e-6


def initialise_from(
    model: PPO,
    env: VecNormalize,
    source: str,
    partial: bool = False,
    folder: Path | None = None,
    task: str | None = None,
) -> None:
    """Copy a trained user's policy weights and observation statistics into a fresh model: the user
    ``source`` names, found in ``folder`` when the caller resolved the name itself. ``task`` is this run's
    task: with ``partial``, a user trained on the same one keeps its value function too."""
    user = load_user(folder or source)
    same_task = task == user.config.task
    if partial:
        _transfer(model, env, user, source, same_task=same_task)
    else:
        _copy_whole(model, env, user, source)
    if (same_task or not partial) and user.normalization is not None and env.norm_reward:
        # The value head was trained on returns scaled by these statistics.
        env.ret_rms = copy.deepcopy(user.normalization.ret_rms)


def _copy_whole(model: PPO, env: VecNormalize, user: User, source: str) -> None:
    """The user's whole policy, value function included, and its observation statistics."""
    for name in ("observation_space", "action_space"):
        theirs, ours = getattr(user.policy, name), getattr(model, name)
        if theirs != ours:
            raise ConfigError(
                f"training.init_from = {source!r}: its {name.replace('_', ' ')} {theirs} differs from this "
                f"run's {ours}; use the same task and perception, or train from scratch"
            )
    try:
        model.policy.load_state_dict(user.policy.policy.state_dict())
    except RuntimeError as error:
        raise ConfigError(
            f"training.init_from = {source!r}: its network does not match this run's ppo settings "
            f"(net_arch, vector_features, cnn_features): {str(error).splitlines()[0]}"
        ) from None
    if user.normalization is not None and env.norm_obs:
        env.obs_rms = copy.deepcopy(user.normalization.obs_rms)


def _vector_layout(policy: Any) -> dict[str, slice]:
    """Where each vector observation sits in the input of the policy's encoder, in the order
    :class:`sim.training.SimUserExtractor` concatenates them."""
    layout, start = {}, 0
    for key in policy.features_extractor.vector_keys:
        size = int(np.prod(policy.observation_space[key].shape))
        layout[key] = slice(start, start + size)
        start += size
    return layout


def _transfer(model: PPO, env: VecNormalize, user: User, source: str, same_task: bool = False) -> None:
    """``init_partial``: start from the policy of a user trained on another task, or on the same task with
    other observations (see :attr:`sim.config.TrainingSettings.init_partial`). Another task's returns mean
    something else, so its value function starts afresh; the same task's carries over (its return
    statistics with it, in :func:`initialise_from`)."""
    theirs_space, ours_space = user.policy.observation_space, model.observation_space
    assert isinstance(theirs_space, spaces.Dict) and isinstance(ours_space, spaces.Dict)
    if user.policy.action_space != model.action_space:
        raise ConfigError(f"training.init_from = {source!r}: it drives other actions ({user.policy.action_space})")
    if "vision" in theirs_space.spaces or "vision" in ours_space.spaces:
        raise ConfigError("training.init_partial reuses vector observations only; use it without vision")
    theirs, ours = user.policy.policy.state_dict(), model.policy.state_dict()
    encoder = "features_extractor.vector.0.weight"
    # The encoder's weights are mapped below; pi_ and vf_features_extractor are the same module.
    value_keys = () if same_task else ("mlp_extractor.value_net", "value_net")
    reused = [key for key in ours if key != encoder and not key.startswith((*value_keys, "pi_", "vf_"))]
    for key in reused:
        if key not in theirs or theirs[key].shape != ours[key].shape:
            raise ConfigError(
                f"training.init_from = {source!r}: its network does not match this run's ppo settings "
                f"(net_arch, vector_features): {key} is {tuple(theirs.get(key, torch.empty(0)).shape)}, "
                f"here {tuple(ours[key].shape)}"
            )
    state = {key: theirs[key].clone() for key in reused}
    weight = torch.zeros_like(ours[encoder])
    stats = user.normalization.obs_rms if user.normalization is not None else None
    fresh_stats = copy.deepcopy(env.obs_rms) if env.norm_obs else None
    theirs_layout, ours_layout = _vector_layout(user.policy.policy), _vector_layout(model.policy)
    for key, ours_slice in ours_layout.items():
        if key not in theirs_layout:
            continue
        theirs_slice = theirs_layout[key]
        size, their_size = ours_slice.stop - ours_slice.start, theirs_slice.stop - theirs_slice.start
        # The same observation of another size: only the target's leading values mean the same.
        shared = size if size == their_size else TargetPerception.common_size if key == TargetPerception.key else 0
        kept = np.array([i for i in range(shared) if stats is None or stats[key].var[i] >= CONSTANT_VARIANCE], int)
        weight[:, ours_slice.start + kept] = theirs[encoder][:, theirs_slice.start + kept]
        if fresh_stats is not None and stats is not None:
            fresh_stats[key].mean[kept] = stats[key].mean[kept]
            fresh_stats[key].var[kept] = stats[key].var[kept]
            fresh_stats[key].count = stats[key].count
    state[encoder] = weight
    model.policy.load_state_dict(state, strict=False)
    if fresh_stats is not None:
        env.obs_rms = fresh_stats
