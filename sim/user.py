"""A trained simulated user: the files of its run folder, and loading its policy from them.

Both training (which writes the folder and may start from another user) and evaluation (which loads
one) import this module; it imports neither.
"""

from __future__ import annotations

import pickle
from dataclasses import dataclass
from pathlib import Path

from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

from sim.config import ConfigError, RunConfig, load_config

CHECKPOINTS = "checkpoints"
FINAL_POLICY = "policy.zip"
FINAL_NORMALIZATION = "vecnormalize.pkl"
#: Trained users shipped with the package, by name.
SHIPPED_USERS = Path(__file__).parent / "users"


@dataclass(frozen=True)
class User:
    """A trained policy with the config it was trained with."""

    name: str
    config: RunConfig
    policy: PPO
    normalization: VecNormalize | None


def latest_checkpoint(run_dir: Path) -> tuple[int, Path] | None:
    found = [(int(p.stem.split("_")[1]), p) for p in (run_dir / CHECKPOINTS).glob("step_*.zip")]
    return max(found) if found else None


def shipped_users() -> list[str]:
    return (
        sorted(p.name for p in SHIPPED_USERS.iterdir() if (p / FINAL_POLICY).exists()) if SHIPPED_USERS.exists() else []
    )


def load_user(user: str | Path, step: int | None = None) -> User:
    """A run folder (its final policy, else its last checkpoint; or the checkpoint at ``step``) or
    the name of a shipped user."""
    folder = Path(user)
    if not folder.is_dir():
        if (SHIPPED_USERS / str(user)).is_dir():
            folder = SHIPPED_USERS / str(user)
        else:
            raise ConfigError(
                f"no run folder or shipped user {str(user)!r}; shipped users: {', '.join(shipped_users())}"
            )
    config = load_config(folder / "config.toml")
    policy_path, normalization_path = folder / FINAL_POLICY, folder / FINAL_NORMALIZATION
    if step is not None:
        policy_path = folder / CHECKPOINTS / f"step_{step}.zip"
        normalization_path = folder / CHECKPOINTS / f"vecnormalize_{step}.pkl"
        if not policy_path.exists():
            raise ConfigError(f"{folder.name} has no checkpoint at step {step}")
    elif not policy_path.exists():
        checkpoint = latest_checkpoint(folder)
        if checkpoint is None:
            raise ConfigError(f"{folder} holds neither {FINAL_POLICY} nor a checkpoint in {CHECKPOINTS}/")
        step, policy_path = checkpoint
        normalization_path = policy_path.with_name(f"vecnormalize_{step}.pkl")
    normalization = None
    if normalization_path.exists():
        with open(normalization_path, "rb") as file:
            normalization = pickle.load(file)
        normalization.training = False
    return User(folder.name, config, PPO.load(policy_path, device="cpu"), normalization)
