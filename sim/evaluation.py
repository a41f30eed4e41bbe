"""Evaluating a trained simulated user: deterministic episodes of its task, and the files they give.

One pipeline for every task. ``evaluate(user, out_dir)`` loads the user, builds its environment, runs the
evaluation its task declares (``sim/tasks/<task>/evaluation.py``: the task's episode loop, trial rows, summary
figures and plots) and writes into ``out_dir`` (the names are :mod:`sim.results`'s, and what the files hold is
written down, a line on each column and key, in ``sim/results.json`` and the task's ``results.json``):

- ``trials.csv``: one row per trial, with the task's columns;
- ``trajectories.npz``: per sample ``episode, trial, time_s, qpos`` (the whole model's, for replay),
  ``joint_angles_rad`` (the 5 DoF), ``fingertip_m``, ``fingertip_velocity_m_per_s``, ``activation`` (26
  muscles), ``target_m``, ``target_radius_m``, plus the task's own keys, and ``joint_names`` and
  ``muscle_names``; a sample after the reset and each control step, and inside the steps of a policy slower
  than 100 Hz every :data:`SAMPLE_INTERVAL_S` (:class:`StepRecorder`);
- ``model.mjb``: the compiled scene (arm, task objects, device) as built, before the first episode changed it
  (tasks resize targets at reset), for replay: the same scene gives the same bytes;
- ``summary.json``: ``warnings`` first when MuJoCo warned (:mod:`sim.monitor`: episodes affected, each warning
  kind with its count and the joints it names, and a sentence for the designer), the user, task, episodes,
  policy rate (by default the training rate) and training rate, variant (for a task with variants), seed and
  the task parameters the episodes ran with (a device by its file name), the task's figures (always
  ``trials``, ``success_rate`` and ``effort``), then the user's config and the library versions;
- ``plots/`` with the task's figures, and ``report.html`` / ``report.pdf`` (:mod:`sim.report`).

An episode in which the simulation became unstable ends there; once more than half of the episodes were
unstable, the evaluation fails with :class:`sim.monitor.UnstableSimulation`. A set ``stop`` flag ends it
within a step with :class:`sim.monitor.EvaluationStopped`.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import importlib
import json
import tempfile
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, cast

import mujoco
import numpy as np
import torch

from sim.body import INDEPENDENT_JOINTS, MUSCLES, joint_name
from sim.config import ConfigError, perception_record, to_mapping
from sim.env import SimUserEnv
from sim.files import write_atomic
from sim.monitor import EpisodeMonitor
from sim.report import write_report
from sim.results import MODEL, PLOTS, SCHEMA, SHARED_TRAJECTORIES, SUMMARY, TRAJECTORIES, TRIALS, ResultsSchema
from sim.scene import BODY_PREFIX
from sim.tasks import TASKS, TaskEntry, task_entry
from sim.training import CHECKPOINTS, METRICS, library_versions, make_env
from sim.user import User, load_user

_NAMES = {"joint_names": INDEPENDENT_JOINTS, "muscle_names": MUSCLES}
"""The arrays of ``trajectories.npz`` written once rather than per step."""
STEP_KEYS = tuple(key for key in SHARED_TRAJECTORIES if key not in _NAMES)
"""Per-step arrays of every task's ``trajectories.npz``."""
_INTEGER_KEYS = ("episode", "trial")

EpisodeProgress = Callable[[int, int], None]
"""Called with (episodes done, episodes in all) after each evaluation episode."""


SAMPLE_INTERVAL_S = 0.01
"""Longest time between two samples of ``trajectories.npz``: a policy slower than 100 Hz is sampled inside its
control steps too, so replays, projections and minimum-jerk comparisons stay smooth."""

Following = Callable[[], dict[str, Any]]
"""A task's own trajectory keys that follow the physics (distances, button depths), read at every sample."""


@dataclass(frozen=True)
class _StepLabels:
    """What the samples inside a control step carry besides the physics: the step in progress's."""

    episode: int
    trial: int
    started_s: float
    target_m: np.ndarray
    target_radius_m: float
    extras: dict[str, Any]


class StepRecorder:
    """The samples of ``trajectories.npz``: the shared keys and the task's ``extra_keys``.

    A task records after the reset and after each control step (:meth:`record`); the recorder also samples the
    physics inside each control step, every :data:`SAMPLE_INTERVAL_S` at most (nothing more at 100 Hz or faster).
    Those samples carry the episode, trial, target and the task's held keys of the step in progress (the last
    record's unless the task says otherwise with :meth:`next_step`), the keys ``following`` gives as they are
    then, and their own time.
    """

    def __init__(
        self,
        env: SimUserEnv,
        extra_keys: Sequence[str] = (),
        integer_keys: Sequence[str] = (),
        following: Following | None = None,
    ):
        model = env.model
        self.env = env
        self._joints = [model.joint(BODY_PREFIX + joint_name(name)).qposadr[0] for name in INDEPENDENT_JOINTS]
        self._integer = (*_INTEGER_KEYS, *integer_keys)
        self.steps: dict[str, list] = {key: [] for key in (*STEP_KEYS, *extra_keys)}
        self._velocity = np.zeros(6)
        self._following = following
        self._labels: _StepLabels | None = None
        env.sample_physics(self._sample_inside_step, SAMPLE_INTERVAL_S)

    def fingertip_position(self) -> np.ndarray:
        return self.env.data.site_xpos[self.env._fingertip].copy()

    def record(
        self, episode: int, trial: int, time_s: float, target_m: np.ndarray, target_radius_m: float, **extras: Any
    ) -> None:
        """A sample at a control step (or the reset) at ``time_s``; the next step's samples carry its labels."""
        self.next_step(episode, trial, target_m, target_radius_m, started_s=time_s, **extras)
        self._sample(episode, trial, time_s, target_m, target_radius_m, extras)

    def next_step(
        self,
        episode: int,
        trial: int,
        target_m: np.ndarray,
        target_radius_m: float,
        *,
        started_s: float | None = None,
        **extras: Any,
    ) -> None:
        """What the samples inside the next control step carry, when the step starts a trial the last record did
        not (``started_s``: when the step starts, by default the last record's time)."""
        if started_s is None:
            if self._labels is None:
                raise ValueError("record the reset before the steps of an episode")
            started_s = self._labels.started_s
        self._labels = _StepLabels(episode, trial, started_s, np.array(target_m, dtype=float), target_radius_m, extras)

    def _sample_inside_step(self, elapsed_s: float) -> None:
        labels = self._labels
        if labels is None:
            raise ValueError("record the reset before the steps of an episode")
        self._sample(labels.episode, labels.trial, labels.started_s + elapsed_s, labels.target_m,
                     labels.target_radius_m, labels.extras)  # fmt: skip

    def _sample(
        self,
        episode: int,
        trial: int,
        time_s: float,
        target_m: np.ndarray,
        target_radius_m: float,
        extras: dict[str, Any],
    ) -> None:
        env, data = self.env, self.env.data
        mujoco.mj_objectVelocity(env.model, data, mujoco.mjtObj.mjOBJ_SITE, env._fingertip, self._velocity, 0)
        values = {
            "episode": episode, "trial": trial, "time_s": time_s, "qpos": data.qpos.copy(),
            "joint_angles_rad": data.qpos[self._joints].copy(), "fingertip_m": self.fingertip_position(),
            "fingertip_velocity_m_per_s": self._velocity[3:].copy(), "activation": data.act[env._act].copy(),
            "target_m": np.array(target_m, dtype=float), "target_radius_m": target_radius_m, **extras,
            **(self._following() if self._following is not None else {}),
        }  # fmt: skip
        if values.keys() != self.steps.keys():
            raise ValueError(f"the step recorder needs exactly {sorted(self.steps)}; got {sorted(values)}")
        for key, value in values.items():
            self.steps[key].append(value)

    def arrays(self) -> dict[str, np.ndarray]:
        arrays = {
            key: np.asarray(value, dtype=np.int32 if key in self._integer else np.float32)
            for key, value in self.steps.items()
        }
        return {**arrays, **{key: np.array(names) for key, names in _NAMES.items()}}


@dataclass
class EvaluationRun:
    """What a task's evaluation runs its episodes with."""

    task: TaskEntry
    """The task's declaration, as the registry holds it: its trial events, its results schema."""
    user: User
    env: SimUserEnv
    episodes: int
    """Episodes asked for; a task may run more (tracking rounds them up to whole sets)."""
    seed: int
    monitor: EpisodeMonitor
    progress: EpisodeProgress | None
    plots_dir: Path
    """Where the task draws its figures."""
    steps: int = 0
    """Control steps run so far, over all episodes."""

    def episode(self, index: int) -> Iterator[tuple[float, dict[str, Any] | None]]:
        """Run deterministic episode ``index`` (seeded ``seed + index``); yield ``(time_s, info)`` after the
        reset (``info`` None) and after each step.

        The episode also ends at a step after which MuJoCo reset the unstable simulation (``monitor``)."""
        env, normalization = self.env, self.user.normalization
        obs, _ = env.reset(seed=self.seed + index)
        yield 0.0, None
        steps, done = 0, False
        while not done:
            normalized = obs if normalization is None else normalization.normalize_obs(obs)
            action, _ = self.user.policy.predict(normalized, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            steps += 1
            self.steps += 1
            done = self.monitor.after_step() or terminated or truncated
            yield steps * env.control_period_s, info
        self.monitor.end_episode()

    def step_recorder(self, integer_keys: Sequence[str] = (), following: Following | None = None) -> StepRecorder:
        """A recorder of the shared arrays and the task's own (its ``results.json``); ``integer_keys`` of those
        are stored as integers, ``following`` reads those that follow the physics at every sample."""
        return StepRecorder(self.env, tuple(self.task.results.own_trajectories), integer_keys, following)

    def episode_done(self, done: int, total: int) -> None:
        if self.progress is not None:
            self.progress(done, total)


@dataclass(frozen=True)
class TaskResults:
    """What a task's evaluation hands back to be written."""

    rows: list[dict[str, Any]]
    """The rows of ``trials.csv``, each with the columns of the task's ``results.json``."""
    recorder: StepRecorder
    """The per-step arrays of ``trajectories.npz``."""
    episodes: int
    """Episodes run."""
    summary: dict[str, Any]
    """The task's own keys of ``summary.json``."""


class TaskEvaluation(Protocol):
    """A task's evaluation (its declaration's ``evaluation``): run the episodes of ``run`` with
    :meth:`EvaluationRun.episode`, draw the task's figures into ``run.plots_dir``, call
    :meth:`EvaluationRun.episode_done` after each episode."""

    def __call__(self, run: EvaluationRun) -> TaskResults: ...


def task_evaluation(entry: TaskEntry) -> TaskEvaluation:
    """The evaluation ``entry`` declares (``"module:function"``), imported now: declarations stay light."""
    module, _, name = entry.evaluation.partition(":")
    return cast(TaskEvaluation, getattr(importlib.import_module(module), name))


def effort_summary(rows: Sequence[dict[str, Any]], steps: int, row_name: str) -> dict[str, float | None]:
    """Mean effort per row of ``trials.csv`` (the key ``mean_per_<row_name>``) and per control step."""
    return {
        f"mean_per_{row_name}": mean_or_none([row["effort"] for row in rows]),
        "mean_per_step": float(sum(row["effort"] for row in rows) / max(steps, 1)),
    }


def mean_or_none(values: Sequence[float]) -> float | None:
    return float(np.mean(values)) if len(values) else None


def _has_variants(entry: TaskEntry) -> bool:
    return "variant" in {f.name for f in dataclasses.fields(entry.config_class)}


@dataclass(frozen=True)
class _Evaluated:
    results: TaskResults
    scene: mujoco.MjModel
    """The compiled scene before the first reset."""
    task_config: Any
    """The task's config as the episodes started (a task may change it between them)."""
    warnings: dict[str, Any] | None


def _run(
    user: User,
    *,
    episodes: int,
    rate_hz: float | None,
    variant: str | None,
    seed: int,
    task_params: dict[str, Any] | None,
    progress: EpisodeProgress | None,
    stop: threading.Event | None,
    plots_dir: Path,
) -> _Evaluated:
    entry = task_entry(user.config.task)
    params = {**user.config.task_params, **(task_params or {})}
    if variant is not None:
        if not _has_variants(entry):
            with_variants = ", ".join(name for name, task in TASKS.items() if _has_variants(task))
            raise ConfigError(f"task variants exist for {with_variants} only, not for {entry.name!r}")
        params["variant"] = variant
    evaluation = task_evaluation(entry)
    # One observation at a time: extra torch threads only spin and steal the core from the physics.
    torch.set_num_threads(1)
    env = make_env(user.config, action_rate_hz=rate_hz, task_params=params)
    scene, task_config = copy.copy(env.model), env.task_config
    try:
        with EpisodeMonitor(env.model, env.data, episodes, stop) as monitor:
            results = evaluation(EvaluationRun(entry, user, env, episodes, seed, monitor, progress, plots_dir))
    finally:
        env.close()
    return _Evaluated(results, scene, task_config, monitor.summary())


def evaluate(
    user: str | Path,
    out_dir: Path,
    *,
    episodes: int = 100,
    rate_hz: float | None = None,
    variant: str | None = None,
    seed: int = 0,
    task_params: dict[str, Any] | None = None,
    device_preview: Path | None = None,
    progress: EpisodeProgress | None = None,
    stop: threading.Event | None = None,
) -> dict[str, Any]:
    """Run ``episodes`` deterministic episodes and write the files described in the module docstring.

    ``rate_hz`` is the policy's rate, by default the one the user was trained at (a policy acts as trained
    only at that rate); ``task_params`` override the task parameters the user was trained with (a device and its
    targets, for instance); ``device_preview`` is a PNG of the device, shown in the reports;
    ``progress`` is called with (episodes done, episodes in all) after each episode. Setting
    ``stop`` ends the evaluation at the next step with :class:`sim.monitor.EvaluationStopped`.
    """
    if episodes < 1:
        raise ConfigError("episodes must be at least 1")
    loaded = load_user(user)
    rate_hz = loaded.config.action_rate_hz if rate_hz is None else rate_hz
    evaluated = _run(loaded, episodes=episodes, rate_hz=rate_hz, variant=variant, seed=seed, task_params=task_params,
                     progress=progress, stop=stop, plots_dir=out_dir / PLOTS)  # fmt: skip
    results, config, entry = evaluated.results, evaluated.task_config, task_entry(loaded.config.task)
    summary: dict[str, Any] = {
        **({"warnings": evaluated.warnings} if evaluated.warnings else {}),
        "user": loaded.name,
        "task": loaded.config.task,
        "episodes": results.episodes,
        "rate_hz": rate_hz,
        "trained_rate_hz": loaded.config.action_rate_hz,
        "perception": perception_record(loaded.config),
        **({"variant": config.variant} if _has_variants(entry) else {}),
        "seed": seed,
        "task_params": _shown_task_params(config),
        **results.summary,
        "config": to_mapping(loaded.config),
        "versions": library_versions(),
    }
    write_results(out_dir, entry.results, evaluated.scene, results, summary, device_preview)
    return summary


def write_results(
    out_dir: Path,
    schema: ResultsSchema,
    scene: mujoco.MjModel,
    results: TaskResults,
    summary: dict[str, Any],
    device_preview: Path | None,
) -> None:
    """Write ``trials.csv``, ``trajectories.npz``, ``model.mjb`` (``scene``), ``summary.json`` and the reports;
    refuse results that differ from the task's ``schema``."""
    arrays = results.recorder.arrays()
    columns = schema.trial_columns
    problems = []
    if any(tuple(row) != columns for row in results.rows):
        problems.append(f"trial rows need the columns {', '.join(columns)}")
    if set(arrays) != set(schema.trajectories):
        problems.append(f"trajectories have {', '.join(arrays)}; the schema names {', '.join(schema.trajectories)}")
    mismatch = schema.summary_mismatch(summary)
    if mismatch:
        problems.append(f"the summary {mismatch}")
    if problems:
        raise ValueError(f"the results differ from the task's {SCHEMA}: {'; '.join(problems)}")
    out_dir.mkdir(parents=True, exist_ok=True)

    def write_trials(tmp: Path) -> None:
        with open(tmp, "w", newline="") as file:
            writer = csv.DictWriter(file, fieldnames=columns)
            writer.writeheader()
            writer.writerows(results.rows)

    write_atomic(out_dir / TRIALS, write_trials)

    def write_npz(tmp: Path) -> None:
        with open(tmp, "wb") as file:
            np.savez_compressed(file, **arrays)  # type: ignore[arg-type]

    write_atomic(out_dir / TRAJECTORIES, write_npz)
    write_atomic(out_dir / MODEL, lambda tmp: mujoco.mj_saveModel(scene, str(tmp)))
    write_atomic(out_dir / SUMMARY, lambda tmp: tmp.write_text(json.dumps(summary, indent=2) + "\n"))
    write_report(out_dir, device_preview)


def _shown_task_params(config: Any) -> dict[str, Any]:
    """The task parameters the episodes ran with, a device by its file name (not a server path)."""
    shown = {f.name: getattr(config, f.name) for f in dataclasses.fields(config)}
    if shown.get("device_path"):
        shown["device_path"] = Path(shown["device_path"]).name
    return {name: list(value) if isinstance(value, tuple) else value for name, value in shown.items()}


@dataclass(frozen=True)
class CurvePoint:
    step: int
    wall_time_s: float | None
    """Training time to this checkpoint: the metrics log's steps over their steps/s, summed, so
    pauses and resumes do not count."""
    success_rate: float
    mean_trial_time_s: float | None
    """None for a task without trial times."""


def learning_curve(
    run_dir: Path, *, episodes: int = 10, rate_hz: float | None = None, seed: int = 10_000
) -> list[CurvePoint]:
    """Success rate of every checkpoint of a run on the task as configured (without the curriculum),
    against training steps and wall time, at ``rate_hz`` (by default the run's training rate). Written to
    ``run_dir/curve.csv``."""
    steps = sorted(int(p.stem.split("_")[1]) for p in (run_dir / CHECKPOINTS).glob("step_*.zip"))
    log = [json.loads(line) for line in (run_dir / METRICS).read_text().splitlines() if line.strip()]
    elapsed, previous_step, wall_at = 0.0, 0, []
    for entry in log:
        elapsed += (entry["step"] - previous_step) / max(entry["steps_per_s"], 1e-9)
        previous_step = entry["step"]
        wall_at.append((entry["step"], elapsed))
    points = []
    for step in steps:
        user = load_user(run_dir, step=step)
        with tempfile.TemporaryDirectory() as plots_dir:  # the curve keeps no figures
            evaluated = _run(user, episodes=episodes, rate_hz=rate_hz, variant=None, seed=seed, task_params=None,
                             progress=None, stop=None, plots_dir=Path(plots_dir))  # fmt: skip
        summary = evaluated.results.summary
        at = next((wall for logged, wall in wall_at if logged >= step), None)
        points.append(
            CurvePoint(
                step=step,
                wall_time_s=None if at is None else round(at, 1),
                success_rate=summary["success_rate"],
                mean_trial_time_s=summary.get("mean_trial_time_s"),
            )
        )

    def write(tmp: Path) -> None:
        with open(tmp, "w", newline="") as file:
            writer = csv.writer(file)
            writer.writerow(["step", "wall_time_s", "success_rate", "mean_trial_time_s"])
            writer.writerows([p.step, p.wall_time_s, p.success_rate, p.mean_trial_time_s] for p in points)

    write_atomic(run_dir / "curve.csv", write)
    return points
