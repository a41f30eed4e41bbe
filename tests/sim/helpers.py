"""What the task tests share: a briefly trained tiny policy, a seeded random rollout and the
observations a shipped config gives."""

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sim.config import PerceptionSettings, PPOSettings, RunConfig, TrainingSettings, load_config
from sim.env import SimUserEnv
from sim.training import make_env, train

REPOSITORY = Path(__file__).parents[2]
CONFIGS = REPOSITORY / "configs"
"""The canonical run configs: a few per task, the shipped users' stages among them."""
EXPERIMENTS = REPOSITORY / "experiments"
"""Run configs that are a record, in a folder per date."""
RUN_CONFIGS = sorted([*CONFIGS.glob("*.toml"), *EXPERIMENTS.glob("*/*.toml")])


def tiny_trained_run(
    tmp_path_factory: pytest.TempPathFactory, task: str, task_params: dict[str, Any], perception: PerceptionSettings
) -> Path:
    """A run folder with a tiny ``task`` policy trained for one rollout of 128 steps: enough to evaluate."""
    run = tmp_path_factory.mktemp(f"{task}_run")
    config = RunConfig(
        task=task,
        task_params=task_params,
        perception=perception,
        ppo=PPOSettings(n_envs=2, n_steps=64, batch_size=64, n_epochs=1, net_arch=(32, 32), vector_features=32),
        training=TrainingSettings(total_steps=128, seed=0, checkpoint_every_steps=128),
    )
    train(config, run)
    return run


def random_rollout(env: SimUserEnv, seed: int, steps: int) -> Iterator[dict[str, np.ndarray]]:
    """Reset ``env`` with ``seed``, then take ``steps`` random actions, the same ones on every call;
    yield the observations, the reset's first."""
    obs, _ = env.reset(seed=seed)
    yield obs
    rng = np.random.default_rng(0)
    for _ in range(steps):
        obs, *_ = env.step(rng.uniform(-1, 1, 26).astype(np.float32))
        yield obs


def shipped_observations(name: str) -> tuple[str, set[str]]:
    """The task of ``configs/<name>.toml`` and the observation entries of the env it makes."""
    config = load_config(CONFIGS / f"{name}.toml")
    env = make_env(config)
    entries = set(env.observation_space.spaces)
    env.close()
    return config.task, entries
