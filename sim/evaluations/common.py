"""What the evaluations of the tasks beyond pointing share: deterministic episodes of a trained
user, a log of every control step, and the result files.

Every evaluation writes into its folder:

- ``trials.csv``: one row per trial, with the task's columns;
- ``trajectories.npz``: per control step ``episode, trial, time_s, qpos`` (the whole model's, for
  replay), ``joint_angles_rad``, ``fingertip_m``, ``fingertip_velocity_m_per_s``, ``activation``,
  ``target_m``, ``target_radius_m`` — the keys of the pointing evaluation — plus the task's own
  keys, and ``joint_names`` and ``muscle_names``;
- ``model.mjb``: the compiled scene the episodes ran in, for replay;
- ``summary.json``: ``warnings`` first when MuJoCo warned (:mod:`sim.monitor`), the task's figures
  (always ``trials`` and ``success_rate``, which the worker reports, and ``headline``, one line for the
  command line), effort, user, config, seed and versions;
- ``plots/`` with the task's figures, and ``report.html`` / ``report.pdf`` (:mod:`sim.report`).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import mujoco
import numpy as np
import torch

from sim.body import INDEPENDENT_JOINTS, MUSCLES, joint_name
from sim.config import ConfigError, to_mapping
from sim.env import SimUserEnv
from sim.files import write_atomic
from sim.monitor import EpisodeMonitor
from sim.report import write_report
from sim.scene import BODY_PREFIX
from sim.training import library_versions, make_env

if TYPE_CHECKING:
    from sim.evaluation import User

#: Per-step keys shared with the pointing evaluation's ``trajectories.npz``.
STEP_KEYS = (
    "episode", "trial", "time_s", "qpos", "joint_angles_rad", "fingertip_m", "fingertip_velocity_m_per_s",
    "activation", "target_m", "target_radius_m",
)  # fmt: skip
_INTEGER_KEYS = ("episode", "trial")

Progress = Callable[[int, int], None]
"""Called with (episodes done, episodes in all) after each evaluation episode."""


def user_env(user: User, rate_hz: float, **task_params: Any) -> SimUserEnv:
    """The user's environment at ``rate_hz`` with ``task_params`` over the trained ones."""
    # One observation at a time: extra torch threads only spin and steal the core from the physics.
    torch.set_num_threads(1)
    return make_env(user.config, action_rate_hz=rate_hz, task_params={**user.config.task_params, **task_params})


def episode_steps(
    user: User, env: SimUserEnv, seed: int, monitor: EpisodeMonitor
) -> Iterator[tuple[float, dict[str, Any] | None]]:
    """Run one deterministic episode; yield ``(time_s, info)`` after the reset (``info`` None) and after each step.

    The episode also ends at a step after which MuJoCo reset the unstable simulation (``monitor``)."""
    obs, _ = env.reset(seed=seed)
    yield 0.0, None
    steps, done = 0, False
    while not done:
        normalized = obs if user.normalization is None else user.normalization.normalize_obs(obs)
        action, _ = user.policy.predict(normalized, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        done = monitor.after_step() or terminated or truncated
        yield steps * env.control_period_s, info
    monitor.end_episode()


class StepLog:
    """The per-step arrays of ``trajectories.npz``: the shared keys and the task's ``extra_keys``."""

    def __init__(self, env: SimUserEnv, extra_keys: Sequence[str] = (), integer_keys: Sequence[str] = ()):
        model = env.model
        self.env = env
        self._joints = [model.joint(BODY_PREFIX + joint_name(name)).qposadr[0] for name in INDEPENDENT_JOINTS]
        self._integer = (*_INTEGER_KEYS, *integer_keys)
        self.steps: dict[str, list] = {key: [] for key in (*STEP_KEYS, *extra_keys)}
        self._velocity = np.zeros(6)

    def record(
        self, episode: int, trial: int, time_s: float, target_m: np.ndarray, target_radius_m: float, **extras: Any
    ) -> None:
        env, data = self.env, self.env.data
        mujoco.mj_objectVelocity(env.model, data, mujoco.mjtObj.mjOBJ_SITE, env._fingertip, self._velocity, 0)
        values = {
            "episode": episode, "trial": trial, "time_s": time_s, "qpos": data.qpos.copy(),
            "joint_angles_rad": data.qpos[self._joints].copy(), "fingertip_m": data.site_xpos[env._fingertip].copy(),
            "fingertip_velocity_m_per_s": self._velocity[3:].copy(), "activation": data.act[env._act].copy(),
            "target_m": np.array(target_m, dtype=float), "target_radius_m": target_radius_m, **extras,
        }  # fmt: skip
        if values.keys() != self.steps.keys():
            raise ValueError(f"step log needs exactly {sorted(self.steps)}; got {sorted(values)}")
        for key, value in values.items():
            self.steps[key].append(value)

    def arrays(self) -> dict[str, np.ndarray]:
        arrays = {
            key: np.asarray(value, dtype=np.int32 if key in self._integer else np.float32)
            for key, value in self.steps.items()
        }
        arrays["joint_names"] = np.array(INDEPENDENT_JOINTS)
        arrays["muscle_names"] = np.array(MUSCLES)
        return arrays


@dataclass(frozen=True)
class TaskResults:
    """What a task's episodes hand to :func:`sim.evaluations.evaluate_task` to write."""

    columns: Sequence[str]
    """The columns of ``trials.csv``."""
    rows: list[dict[str, Any]]
    """The rows of ``trials.csv``."""
    log: StepLog
    """The per-step arrays of ``trajectories.npz``."""
    episodes: int
    """Episodes run; a task may run more than asked for."""
    summary: dict[str, Any]
    """The task's own keys of ``summary.json``."""


class TaskEpisodes(Protocol):
    """A task's evaluation: run ``episodes`` from ``seed`` on in ``env`` with :func:`episode_steps`, draw
    the task's figures into ``plots_dir``, and call ``progress`` after each episode."""

    def __call__(
        self,
        user: User,
        env: SimUserEnv,
        *,
        episodes: int,
        seed: int,
        progress: Progress | None,
        monitor: EpisodeMonitor,
        plots_dir: Path,
    ) -> TaskResults: ...


def check_options(user: User, episodes: int, variant: str | None) -> None:
    if episodes < 1:
        raise ConfigError("episodes must be at least 1")
    if variant is not None:
        raise ConfigError(f"task variants exist for pointing only, not for {user.config.task!r}")


def full_summary(
    user: User, rate_hz: float, seed: int, results: TaskResults, warnings: dict[str, Any] | None
) -> dict[str, Any]:
    """``summary.json``: MuJoCo's ``warnings`` if any, the user and the options, the task's keys, then the
    config and the versions."""
    return {
        **({"warnings": warnings} if warnings else {}),
        "user": user.name, "task": user.config.task, "episodes": results.episodes, "rate_hz": rate_hz, "seed": seed,
        **results.summary, "config": to_mapping(user.config), "versions": library_versions(),
    }  # fmt: skip


def effort_summary(rows: Sequence[dict[str, Any]], log: StepLog, row_name: str) -> dict[str, float]:
    """Mean effort per row of ``trials.csv`` (the key ``mean_per_<row_name>``) and per control step."""
    steps = sum(1 for time_s in log.steps["time_s"] if time_s > 0)
    return {
        f"mean_per_{row_name}": float(np.mean([row["effort"] for row in rows])),
        "mean_per_step": float(sum(row["effort"] for row in rows) / max(steps, 1)),
    }


def write_results(
    out_dir: Path, env: SimUserEnv, results: TaskResults, summary: dict[str, Any], device_preview: Path | None
) -> None:
    """Write ``trials.csv``, ``trajectories.npz``, ``model.mjb``, ``summary.json`` and the reports."""
    out_dir.mkdir(parents=True, exist_ok=True)

    def write_trials(tmp: Path) -> None:
        with open(tmp, "w", newline="") as file:
            writer = csv.DictWriter(file, fieldnames=list(results.columns))
            writer.writeheader()
            writer.writerows(results.rows)

    write_atomic(out_dir / "trials.csv", write_trials)
    arrays = results.log.arrays()

    def write_npz(tmp: Path) -> None:
        with open(tmp, "wb") as file:
            np.savez_compressed(file, **arrays)  # type: ignore[arg-type]

    write_atomic(out_dir / "trajectories.npz", write_npz)
    write_atomic(out_dir / "model.mjb", lambda tmp: mujoco.mj_saveModel(env.model, str(tmp)))
    write_atomic(out_dir / "summary.json", lambda tmp: tmp.write_text(json.dumps(summary, indent=2) + "\n"))
    write_report(out_dir, device_preview)


def mean_or_none(values: Sequence[float]) -> float | None:
    return float(np.mean(values)) if len(values) else None
