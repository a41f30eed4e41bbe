"""Evaluating a trained simulated user: deterministic episodes, per-trial table, trajectories,
summary and plots (paper §4.2).

``evaluate(user, out_dir)`` writes:

- ``trials.csv``: one row per trial (the time between two target appearances): ``episode, trial,
  start_x/y/z`` (fingertip when the target appeared), ``target_x/y/z``, ``distance_m`` (start to
  target centre), ``width_m`` (target diameter), ``movement_time_s`` (appearance until the
  fingertip entered the target for the dwell that hit it; the timeout for a miss),
  ``trial_time_s`` (appearance until hit or timeout), ``hit`` (0/1), ``end_x/y/z`` (fingertip
  when the trial ended) and ``effort`` (summed neural effort);
- ``trajectories.npz``: per control step ``episode, trial, time_s, qpos`` (the whole model's, for
  replay), ``joint_angles_rad`` (the 5 DoF), ``fingertip_m``, ``fingertip_velocity_m_per_s``,
  ``activation`` (26 muscles), ``target_m``, ``target_radius_m``, plus ``joint_names`` and
  ``muscle_names``;
- ``model.mjb``: the compiled scene the episodes ran in (arm, task objects, device), for replay;
- ``summary.json``: ``warnings`` first when MuJoCo warned (:mod:`sim.monitor`: episodes affected, each
  warning kind with its count and the joints it names, and a sentence for the designer), success rate,
  trial and movement times, Fitts fit (``fitts``: all hit trials,
  the paper's method; ``fitts_between_targets``: without each episode's first trial, which starts
  from the resting arm, as ISO sequences do), effective throughput, effort, the minimum-jerk
  comparison, and the user, config, seed and library versions;
- ``plots/``: ``fitts``, ``projected_by_width``, ``min_jerk`` and ``movement_time``, each as SVG and PNG;
- ``report.html`` and ``report.pdf``: the figures, plots, device preview, config and versions (`sim.report`).

An episode in which the simulation became unstable ends there; once more than half of the episodes were
unstable, the evaluation fails with :class:`sim.monitor.UnstableSimulation`. A set ``stop`` flag ends it
within a step with :class:`sim.monitor.EvaluationStopped`.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import pickle
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

from sim import analysis, plots
from sim.body import INDEPENDENT_JOINTS, MUSCLES, joint_name
from sim.config import ConfigError, RunConfig, load_config, to_mapping
from sim.env import SimUserEnv
from sim.files import write_atomic
from sim.monitor import EpisodeMonitor
from sim.report import write_report
from sim.scene import BODY_PREFIX
from sim.training import CHECKPOINTS, FINAL_NORMALIZATION, FINAL_POLICY, latest_checkpoint, library_versions, make_env

#: Trained users shipped with the package, by name.
SHIPPED_USERS = Path(__file__).parent / "users"

TRIAL_COLUMNS = (
    "episode", "trial", "start_x", "start_y", "start_z", "target_x", "target_y", "target_z", "distance_m",
    "width_m", "movement_time_s", "trial_time_s", "hit", "end_x", "end_y", "end_z", "effort",
)  # fmt: skip


@dataclass(frozen=True)
class User:
    """A trained policy with the config it was trained with."""

    name: str
    config: RunConfig
    policy: PPO
    normalization: VecNormalize | None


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


@dataclass
class _Trial:
    episode: int
    index: int
    start: np.ndarray
    target: np.ndarray
    radius_m: float
    started_s: float
    effort: float = 0.0


class _Recorder:
    """Collects trials and per-step trajectories while episodes run."""

    def __init__(self, env: SimUserEnv):
        model = env.model
        self.env = env
        self.joints = [model.joint(BODY_PREFIX + joint_name(name)).qposadr[0] for name in INDEPENDENT_JOINTS]
        self.muscles = [model.actuator(BODY_PREFIX + name).id for name in MUSCLES]
        self.fingertip = env._fingertip
        self.rows: list[dict[str, Any]] = []
        self.steps: dict[str, list] = {key: [] for key in (
            "episode", "trial", "time_s", "qpos", "joint_angles_rad", "fingertip_m", "fingertip_velocity_m_per_s",
            "activation", "target_m", "target_radius_m",
        )}  # fmt: skip
        self._velocity = np.zeros(6)
        self.env_steps = 0
        self.warnings: dict[str, Any] | None = None
        """The ``warnings`` entry of ``summary.json`` (see :class:`sim.monitor.EpisodeMonitor`)."""

    def fingertip_position(self) -> np.ndarray:
        return self.env.data.site_xpos[self.fingertip].copy()

    def open_trial(self, episode: int, index: int, time_s: float) -> _Trial:
        task = self.env.task
        return _Trial(
            episode, index, self.fingertip_position(), task.target_position.copy(), task.target_radius_m, time_s
        )

    def record_step(self, trial: _Trial, time_s: float) -> None:
        data = self.env.data
        mujoco.mj_objectVelocity(self.env.model, data, mujoco.mjtObj.mjOBJ_SITE, self.fingertip, self._velocity, 0)
        steps = self.steps
        steps["episode"].append(trial.episode)
        steps["trial"].append(trial.index)
        steps["time_s"].append(time_s)
        steps["qpos"].append(data.qpos.copy())
        steps["joint_angles_rad"].append(data.qpos[self.joints].copy())
        steps["fingertip_m"].append(self.fingertip_position())
        steps["fingertip_velocity_m_per_s"].append(self._velocity[3:].copy())
        steps["activation"].append(data.act[self.env._act].copy())
        steps["target_m"].append(trial.target.copy())
        steps["target_radius_m"].append(trial.radius_m)

    def close_trial(self, trial: _Trial, time_s: float, hit: bool) -> None:
        config = self.env.task.config
        trial_time = time_s - trial.started_s
        end = self.fingertip_position()
        self.rows.append({
            "episode": trial.episode, "trial": trial.index,
            "start_x": trial.start[0], "start_y": trial.start[1], "start_z": trial.start[2],
            "target_x": trial.target[0], "target_y": trial.target[1], "target_z": trial.target[2],
            "distance_m": float(np.linalg.norm(trial.target - trial.start)), "width_m": 2 * trial.radius_m,
            "movement_time_s": trial_time - config.dwell_time_s if hit else trial_time,
            "trial_time_s": trial_time, "hit": int(hit),
            "end_x": end[0], "end_y": end[1], "end_z": end[2], "effort": trial.effort,
        })  # fmt: skip


def _normalize(user: User, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return obs if user.normalization is None else user.normalization.normalize_obs(obs)  # type: ignore[return-value]


EpisodeProgress = Callable[[int, int], None]
"""Called with (episodes done, episodes in all) after each evaluation episode."""


def run_episodes(
    user: User,
    episodes: int,
    rate_hz: float,
    variant: str | None,
    seed: int,
    *,
    task_params: dict[str, Any] | None = None,
    progress: EpisodeProgress | None = None,
    stop: threading.Event | None = None,
) -> _Recorder:
    params = {**user.config.task_params, **(task_params or {})}
    if variant is not None:
        params["variant"] = variant
    # One observation at a time: extra torch threads only spin and steal the core from the physics.
    torch.set_num_threads(1)
    env = make_env(user.config, action_rate_hz=rate_hz, task_params=params)
    recorder = _Recorder(env)
    period = env.control_period_s
    try:
        with EpisodeMonitor(env.model, env.data, episodes, stop) as monitor:
            for episode in range(episodes):
                obs, _ = env.reset(seed=seed + episode)
                time_s, trial_index = 0.0, 0
                trial = recorder.open_trial(episode, trial_index, time_s)
                recorder.record_step(trial, time_s)
                terminated = truncated = False
                while not (terminated or truncated):
                    action, _ = user.policy.predict(_normalize(user, obs), deterministic=True)
                    obs, _, terminated, truncated, info = env.step(action)
                    truncated = monitor.after_step() or truncated  # MuJoCo reset the simulation
                    time_s += period
                    recorder.env_steps += 1
                    trial.effort += info["effort"]
                    if info["hit"] or info["timeout"]:
                        recorder.record_step(trial, time_s)
                        recorder.close_trial(trial, time_s, bool(info["hit"]))
                        trial_index += 1
                        trial = recorder.open_trial(episode, trial_index, time_s)
                    recorder.record_step(trial, time_s)
                monitor.end_episode()
                if progress is not None:
                    progress(episode + 1, episodes)
    finally:
        env.close()
    recorder.warnings = monitor.summary()
    return recorder


def _trial_table(rows: list[dict[str, Any]]) -> analysis.TrialTable:
    def column(name: str) -> np.ndarray:
        return np.array([row[name] for row in rows])

    def points(prefix: str) -> np.ndarray:
        return np.column_stack([column(f"{prefix}_{axis}") for axis in "xyz"])

    return analysis.TrialTable(
        episode=column("episode"), trial=column("trial"),
        start_position_m=points("start"), target_position_m=points("target"),
        distance_m=column("distance_m"), width_m=column("width_m"),
        movement_time_s=column("movement_time_s"), hit=column("hit").astype(bool), endpoint_m=points("end"),
    )  # fmt: skip


def _fit_fitts(table: analysis.TrialTable, rows: slice | np.ndarray) -> tuple[analysis.FittsFit | None, dict[str, Any]]:
    """The Fitts fit of the trials ``rows`` selects, and its summary entry (the reason when it cannot be fitted)."""
    try:
        fit = analysis.fit_fitts(table.distance_m[rows], table.width_m[rows], table.movement_time_s[rows],
                                 table.hit[rows])  # fmt: skip
    except ValueError as error:
        return None, {"error": str(error)}
    return fit, {"a_s": fit.a_s, "b_s_per_bit": fit.b_s_per_bit, "r_squared": fit.r_squared,
                 "n_groups": fit.n_groups, "n_trials": fit.n_trials}  # fmt: skip


def _analyse(recorder: _Recorder, out_dir: Path) -> dict[str, Any]:
    table = _trial_table(recorder.rows)
    results: dict[str, Any] = {}
    plot_dir = out_dir / "plots"
    plot_dir.mkdir(exist_ok=True)
    fit, results["fitts"] = _fit_fitts(table, slice(None))
    if fit is not None:
        plots.plot_fitts(fit, plot_dir, trials=table)
    # The first trial of an episode starts from the resting arm, not from a target: ISO sequences skip it.
    movements = table.trial > 0
    _, results["fitts_between_targets"] = _fit_fitts(table, movements)
    try:
        previous = analysis.previous_target_positions(table)
        throughput = analysis.effective_throughput(
            previous[movements], table.target_position_m[movements], table.endpoint_m[movements],  # type: ignore[index]
            table.movement_time_s[movements], table.hit[movements], table.episode[movements],
        )  # fmt: skip
        results["throughput"] = {
            "throughput_bits_per_s": throughput.throughput_bits_per_s,
            "error_rate": throughput.error_rate,
            "mean_effective_width_m": float(np.mean(throughput.effective_width_m)),
            "mean_effective_id_bits": float(np.mean(throughput.effective_id_bits)),
            "sequences": int(throughput.sequence_ids.size),
        }
    except ValueError as error:
        results["throughput"] = {"error": str(error)}
    steps = {key: np.asarray(value) for key, value in recorder.steps.items()}
    results["joint_angles_deg"] = analysis.joint_angle_spread(steps["joint_angles_rad"], INDEPENDENT_JOINTS)
    projections, widths, comparisons = [], [], []
    for row in recorder.rows:
        if not row["hit"] or row["trial"] == 0:
            continue
        rows = (steps["episode"] == row["episode"]) & (steps["trial"] == row["trial"])
        trajectory = analysis.Trajectory(steps["time_s"][rows], steps["fingertip_m"][rows],
                                         steps["fingertip_velocity_m_per_s"][rows])  # fmt: skip
        start = np.array([row["start_x"], row["start_y"], row["start_z"]])
        target = np.array([row["target_x"], row["target_y"], row["target_z"]])
        projection = analysis.project_trajectory(trajectory, start, target)
        entry = analysis.first_entry_index(trajectory, target, row["width_m"] / 2)
        projections.append(projection)
        widths.append(row["width_m"])
        if entry is not None and entry >= 1:
            comparisons.append((row["movement_time_s"], analysis.compare_minimum_jerk(projection, entry)))
    if projections:
        plots.plot_projected_by_width(analysis.mean_projection_by_width(projections, widths), plot_dir)
    if comparisons:
        comparisons.sort(key=lambda item: item[0])
        plots.plot_min_jerk(comparisons[len(comparisons) // 2][1], plot_dir)
        results["minimum_jerk"] = {
            "mean_position_rmse": float(np.mean([c.position_rmse for _, c in comparisons])),
            "mean_velocity_rmse_per_s": float(np.mean([c.velocity_rmse_per_s for _, c in comparisons])),
            "trials": len(comparisons),
        }
    return results


def evaluate(
    user: str | Path,
    out_dir: Path,
    *,
    episodes: int = 100,
    rate_hz: float = 100.0,
    variant: str | None = None,
    seed: int = 0,
    task_params: dict[str, Any] | None = None,
    device_preview: Path | None = None,
    progress: EpisodeProgress | None = None,
    stop: threading.Event | None = None,
) -> dict[str, Any]:
    """Run ``episodes`` deterministic episodes and write the files described in the module docstring.

    ``task_params`` override the task parameters the user was trained with (a device and its
    targets, for instance); ``device_preview`` is a PNG of the device, shown in the reports. Setting
    ``stop`` ends the evaluation at the next step with :class:`sim.monitor.EvaluationStopped`.
    """
    if episodes < 1:
        raise ConfigError("episodes must be at least 1")
    loaded = load_user(user)
    if loaded.config.task != "pointing":
        # Tracking, choice reaction and remote driving: each task's own evaluation and files.
        from sim.evaluations import evaluate_task  # it imports this module

        return evaluate_task(loaded, out_dir, episodes=episodes, rate_hz=rate_hz, seed=seed, variant=variant,
                             task_params=task_params, device_preview=device_preview, progress=progress,
                             stop=stop)  # fmt: skip
    out_dir.mkdir(parents=True, exist_ok=True)
    recorder = run_episodes(loaded, episodes, rate_hz, variant, seed, task_params=task_params, progress=progress,
                            stop=stop)  # fmt: skip

    def write_trials(tmp: Path) -> None:
        with open(tmp, "w", newline="") as file:
            writer = csv.DictWriter(file, fieldnames=TRIAL_COLUMNS)
            writer.writeheader()
            writer.writerows(recorder.rows)

    write_atomic(out_dir / "trials.csv", write_trials)
    arrays: dict[str, Any] = {key: np.asarray(value, dtype=np.float32 if key not in ("episode", "trial") else np.int32)
              for key, value in recorder.steps.items()}  # fmt: skip
    arrays["joint_names"] = np.array(INDEPENDENT_JOINTS)
    arrays["muscle_names"] = np.array(MUSCLES)

    def write_npz(tmp: Path) -> None:
        with open(tmp, "wb") as file:
            np.savez_compressed(file, **arrays)

    write_atomic(out_dir / "trajectories.npz", write_npz)
    # The compiled scene (arm, task objects, device) that the replay viewer draws the qpos on.
    write_atomic(out_dir / "model.mjb", lambda tmp: mujoco.mj_saveModel(recorder.env.model, str(tmp)))
    rows = recorder.rows
    hits = [row for row in rows if row["hit"]]
    summary: dict[str, Any] = {
        **({"warnings": recorder.warnings} if recorder.warnings else {}),
        "user": loaded.name,
        "episodes": episodes,
        "rate_hz": rate_hz,
        "variant": variant or loaded.config.task_params.get("variant", "random"),
        "seed": seed,
        "task_params": _shown_task_params(recorder.env.task.config),
        "trials": len(rows),
        "hits": len(hits),
        "success_rate": len(hits) / len(rows) if rows else 0.0,
        "mean_trial_time_s": float(np.mean([row["trial_time_s"] for row in rows])) if rows else None,
        "mean_movement_time_s": float(np.mean([row["movement_time_s"] for row in hits])) if hits else None,
        "effort": {
            "mean_per_trial": float(np.mean([row["effort"] for row in rows])) if rows else None,
            "mean_per_step": float(sum(row["effort"] for row in rows) / max(recorder.env_steps, 1)),
        },
        **_analyse(recorder, out_dir),
        "config": to_mapping(loaded.config),
        "versions": library_versions(),
    }
    write_atomic(out_dir / "summary.json", lambda tmp: tmp.write_text(json.dumps(summary, indent=2) + "\n"))
    write_report(out_dir, device_preview)
    return summary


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
    mean_trial_time_s: float


def learning_curve(
    run_dir: Path, *, episodes: int = 10, rate_hz: float = 100.0, seed: int = 10_000
) -> list[CurvePoint]:
    """Success rate of every checkpoint of a run on the task as configured (without the curriculum),
    against training steps and wall time. Written to ``run_dir/curve.csv``."""
    steps = sorted(int(p.stem.split("_")[1]) for p in (run_dir / CHECKPOINTS).glob("step_*.zip"))
    log = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines() if line.strip()]
    elapsed, previous_step, wall_at = 0.0, 0, []
    for entry in log:
        elapsed += (entry["step"] - previous_step) / max(entry["steps_per_s"], 1e-9)
        previous_step = entry["step"]
        wall_at.append((entry["step"], elapsed))
    points = []
    for step in steps:
        user = load_user(run_dir, step=step)
        rows = run_episodes(user, episodes, rate_hz, None, seed).rows
        at = next((wall for logged, wall in wall_at if logged >= step), None)
        points.append(
            CurvePoint(
                step=step,
                wall_time_s=None if at is None else round(at, 1),
                success_rate=sum(row["hit"] for row in rows) / len(rows),
                mean_trial_time_s=float(np.mean([row["trial_time_s"] for row in rows])),
            )
        )

    def write(tmp: Path) -> None:
        with open(tmp, "w", newline="") as file:
            writer = csv.writer(file)
            writer.writerow(["step", "wall_time_s", "success_rate", "mean_trial_time_s"])
            writer.writerows([p.step, p.wall_time_s, p.success_rate, p.mean_trial_time_s] for p in points)

    write_atomic(run_dir / "curve.csv", write)
    return points
