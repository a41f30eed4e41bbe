"""Evaluating a pointing user (paper §4.2): a trial per target, from its appearance to a hit or the timeout.

Besides what every evaluation writes (:mod:`sim.evaluation`; the columns and keys with a line each are in
``results.json``): ``trials.csv`` has a row per trial; ``trajectories.npz`` only the shared arrays (``target_m``
and ``target_radius_m`` are the current target's); ``summary.json`` has the success rate, trial and movement
times, the Fitts fit (``fitts``: all hit trials, the paper's method; ``fitts_between_targets``: without each
episode's first trial, which starts from the resting arm, as ISO sequences do), the effective throughput, the
joint angles' spread and the minimum-jerk comparison; ``plots/`` has ``fitts``, ``projected_by_width`` and
``min_jerk`` (and the report adds ``movement_time``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sim import analysis
from sim.body import INDEPENDENT_JOINTS, joint_name
from sim.env import SimUserEnv
from sim.evaluation import EvaluationRun, StepRecorder, TaskResults, effort_summary, mean_or_none
from sim.scene import BODY_PREFIX
from sim.tasks.pointing.plots import plot_fitts, plot_min_jerk, plot_projected_by_width


@dataclass
class _Trial:
    episode: int
    index: int
    start: np.ndarray
    target: np.ndarray
    radius_m: float
    started_s: float
    effort: float = 0.0
    shoulder_torque_sum_nm: float = 0.0
    steps: int = 0


def _open_trial(env: SimUserEnv, recorder: StepRecorder, episode: int, index: int, time_s: float) -> _Trial:
    task = env.task
    return _Trial(
        episode, index, recorder.fingertip_position(), task.target_position.copy(), task.target_radius_m, time_s
    )


def _trial_row(env: SimUserEnv, recorder: StepRecorder, trial: _Trial, time_s: float, hit: bool) -> dict[str, Any]:
    config = env.task.config
    trial_time = time_s - trial.started_s
    end = recorder.fingertip_position()
    return {
        "episode": trial.episode, "trial": trial.index,
        "start_x": trial.start[0], "start_y": trial.start[1], "start_z": trial.start[2],
        "target_x": trial.target[0], "target_y": trial.target[1], "target_z": trial.target[2],
        "distance_m": float(np.linalg.norm(trial.target - trial.start)), "width_m": 2 * trial.radius_m,
        "movement_time_s": trial_time - config.dwell_time_s if hit else trial_time,
        "trial_time_s": trial_time, "hit": int(hit),
        "end_x": end[0], "end_y": end[1], "end_z": end[2], "effort": trial.effort,
        "shoulder_torque_nm": trial.shoulder_torque_sum_nm / trial.steps if trial.steps else 0.0,
    }  # fmt: skip


SHOULDER_JOINTS = INDEPENDENT_JOINTS[:3]
"""The shoulder's degrees of freedom (plane of elevation, elevation, rotation)."""


def shoulder_dofs(env: SimUserEnv) -> list[int]:
    """Where the shoulder's degrees of freedom sit in the model's velocity vector."""
    return [int(env.model.joint(BODY_PREFIX + joint_name(name)).dofadr[0]) for name in SHOULDER_JOINTS]


def shoulder_torque_nm(env: SimUserEnv, dofs: list[int]) -> float:
    """The magnitude of the muscles' torque about the shoulder now (N·m): the load that holding the arm up in
    front of a panel costs, the quantity consumed-endurance models are built on (Hincapié-Ramos et al., CHI
    2014), here without assuming a strength model."""
    return float(np.linalg.norm(env.data.qfrc_actuator[dofs]))


def run_episodes(run: EvaluationRun) -> TaskResults:
    """A trial per target; the step that ends one is recorded twice, as the last of its trial and the first of the
    next, whose target appears then."""
    env, events = run.env, run.task.trial_events
    recorder = run.step_recorder()
    rows: list[dict[str, Any]] = []
    dofs = shoulder_dofs(env)

    def record(trial: _Trial, time_s: float) -> None:
        recorder.record(trial.episode, trial.index, time_s, trial.target, trial.radius_m)

    for episode in range(run.episodes):
        time_s, trial_index = 0.0, 0
        for _, info in run.episode(episode):
            if info is None:  # reset: the first target is up
                trial = _open_trial(env, recorder, episode, trial_index, time_s)
                record(trial, time_s)
                continue
            # A running sum of control periods, unlike the other tasks' steps × period: the pointing results
            # have always been timed so, and the two differ in the last bits.
            time_s += env.control_period_s
            trial.effort += info["effort"]
            trial.shoulder_torque_sum_nm += shoulder_torque_nm(env, dofs)
            trial.steps += 1
            if events.ended(info):
                record(trial, time_s)
                rows.append(_trial_row(env, recorder, trial, time_s, events.succeeded(info)))
                trial_index += 1
                trial = _open_trial(env, recorder, episode, trial_index, time_s)
            record(trial, time_s)
        run.episode_done(episode + 1, run.episodes)

    hits = [row for row in rows if row["hit"]]
    summary: dict[str, Any] = {
        "trials": len(rows),
        "hits": len(hits),
        "success_rate": len(hits) / len(rows) if rows else 0.0,
        "mean_trial_time_s": mean_or_none([row["trial_time_s"] for row in rows]),
        "mean_movement_time_s": mean_or_none([row["movement_time_s"] for row in hits]),
        "effort": effort_summary(rows, run.steps, "trial"),
        **_analyse(rows, recorder, run.plots_dir),
    }
    return TaskResults(rows, recorder, run.episodes, summary)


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


def _analyse(rows: list[dict[str, Any]], recorder: StepRecorder, plot_dir: Path) -> dict[str, Any]:
    table = _trial_table(rows)
    results: dict[str, Any] = {}
    plot_dir.mkdir(parents=True, exist_ok=True)
    fit, results["fitts"] = _fit_fitts(table, slice(None))
    if fit is not None:
        plot_fitts(fit, plot_dir, trials=table)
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
    overshoot, dwell_speed = np.full(len(rows), np.nan), np.full(len(rows), np.nan)
    for index, row in enumerate(rows):
        if not row["hit"]:
            continue
        in_trial = (steps["episode"] == row["episode"]) & (steps["trial"] == row["trial"])
        dwell_speed[index] = _dwell_speed(steps, in_trial, row)
        if row["trial"] == 0:
            continue
        trajectory = analysis.Trajectory(steps["time_s"][in_trial], steps["fingertip_m"][in_trial],
                                         steps["fingertip_velocity_m_per_s"][in_trial])  # fmt: skip
        start = np.array([row["start_x"], row["start_y"], row["start_z"]])
        target = np.array([row["target_x"], row["target_y"], row["target_z"]])
        projection = analysis.project_trajectory(trajectory, start, target)
        overshoot[index] = max(0.0, float(projection.position.max()) - 1.0) * projection.distance_m
        entry = analysis.first_entry_index(trajectory, target, row["width_m"] / 2)
        projections.append(projection)
        widths.append(row["width_m"])
        if entry is not None and entry >= 1:
            comparisons.append((row["movement_time_s"], analysis.compare_minimum_jerk(projection, entry)))
    if rows:
        results["by_radius_band"] = analysis.radius_band_table(
            table.width_m / 2,
            table.hit,
            table.movement_time_s,
            [row["trial_time_s"] for row in rows],
            overshoot,
            dwell_speed,
        )
    if projections:
        plot_projected_by_width(analysis.mean_projection_by_width(projections, widths), plot_dir)
        results["peak_velocity_by_width"] = [
            dataclasses.asdict(group) for group in analysis.peak_velocity_by_width(projections, widths)
        ]
    if comparisons:
        comparisons.sort(key=lambda item: item[0])
        plot_min_jerk(comparisons[len(comparisons) // 2][1], plot_dir)
        results["minimum_jerk"] = {
            "mean_position_rmse": float(np.mean([c.position_rmse for _, c in comparisons])),
            "mean_velocity_rmse_per_s": float(np.mean([c.velocity_rmse_per_s for _, c in comparisons])),
            "trials": len(comparisons),
        }
    return results


def _dwell_speed(steps: dict[str, np.ndarray], in_trial: np.ndarray, row: dict[str, Any]) -> float:
    """A hit's mean fingertip speed (m/s) over the samples of its dwell: those after the movement time, the
    trial's last ``trial_time_s - movement_time_s`` seconds (the sample at the movement time itself is the
    control step before the fingertip entered)."""
    times = steps["time_s"][in_trial]
    dwell_after = times[-1] - (row["trial_time_s"] - row["movement_time_s"]) + 1e-6
    speeds = np.linalg.norm(steps["fingertip_velocity_m_per_s"][in_trial][times > dwell_after], axis=1)
    return float(speeds.mean())
