"""Evaluating a tracking user (paper §4.3.1, Fig. 7).

The user tracks targets whose highest frequency ``f_max`` is each of :data:`F_MAX_HZ` in turn
(1 Hz lies beyond the training range); ``episodes`` are split evenly over them, so 40 gives the
paper's 10 per frequency. Besides what every evaluation writes (:mod:`sim.evaluation`; the columns and
keys with a line each are in ``results.json``): ``trials.csv`` has a row per episode; ``summary.json`` the
mean distance and the fraction of time inside the target per ``f_max`` and overall (``success_rate`` is that
fraction over all episodes); ``plots/tracking_distance`` the distance to the target centre against time on a
log axis, the mean of each ``f_max`` as a line and its range as a band, the target radius dashed (Fig. 7).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sim.evaluation import EvaluationRun, TaskResults, effort_summary, mean_or_none
from sim.tasks.tracking.plots import plot_distance
from sim.tasks.tracking.task import TrackingTask

F_MAX_HZ = (0.05, 0.25, 0.5, 1.0)
"""Highest target frequencies evaluated (paper Fig. 7)."""


def run_episodes(run: EvaluationRun) -> TaskResults:
    env = run.env
    per_frequency = math.ceil(run.episodes / len(F_MAX_HZ))
    total = per_frequency * len(F_MAX_HZ)
    task = env.task
    assert isinstance(task, TrackingTask)
    radius = task.target_radius_m

    def distance_to_centre_m() -> float:
        return float(np.linalg.norm(env.data.site_xpos[env._fingertip] - task.target_position))

    log = run.step_recorder(following=lambda: {"distance_to_centre_m": distance_to_centre_m()})
    rows: list[dict[str, Any]] = []
    episode = 0
    for level, f_max in enumerate(F_MAX_HZ):
        env.update_task_config(f_max_hz=f_max)
        for _ in range(per_frequency):
            distances, effort, first_inside = [], 0.0, None
            for time_s, info in run.episode(episode):
                distance = distance_to_centre_m()
                log.record(episode, level, time_s, task.target_position, radius, f_max_hz=f_max)
                if info is None:
                    continue
                distances.append(distance)
                effort += info["effort"]
                if first_inside is None and info["inside_target"]:
                    first_inside = time_s
            inside = np.array(distances) <= radius
            entry = len(inside) if first_inside is None else int(np.argmax(inside))
            rows.append({
                "episode": episode, "f_max_hz": f_max, "mean_distance_m": float(np.mean(distances)),
                "final_distance_m": distances[-1], "first_inside_s": "" if first_inside is None else first_inside,
                "inside_fraction": float(inside.mean()),
                "inside_fraction_after_entry": float(inside[entry:].mean()) if entry < len(inside) else 0.0,
                "effort": effort,
            })  # fmt: skip
            episode += 1
            run.episode_done(episode, total)

    by_frequency = {}
    for f_max in F_MAX_HZ:
        chosen = [row for row in rows if row["f_max_hz"] == f_max]
        by_frequency[str(f_max)] = {
            "episodes": len(chosen),
            "mean_distance_m": mean_or_none([row["mean_distance_m"] for row in chosen]),
            "inside_fraction": mean_or_none([row["inside_fraction"] for row in chosen]),
            "inside_fraction_after_entry": mean_or_none([row["inside_fraction_after_entry"] for row in chosen]),
        }
    inside_fraction = float(np.mean([row["inside_fraction"] for row in rows]))
    mean_distance = float(np.mean([row["mean_distance_m"] for row in rows]))
    plot_distance(log, F_MAX_HZ, radius, run.plots_dir)
    summary: dict[str, Any] = {
        "trials": len(rows),
        "success_rate": inside_fraction,
        "inside_fraction": inside_fraction,
        "mean_distance_m": mean_distance,
        "target_radius_m": radius,
        "by_f_max_hz": by_frequency,
        "effort": effort_summary(rows, run.steps, "episode"),
        "figures": {
            "Episodes": str(len(rows)),
            "Time inside the target": f"{100 * inside_fraction:.1f} %",
            "Mean distance to the target centre": f"{mean_distance:.3f} m",
            **{
                f"Inside at f_max = {f} Hz": f"{100 * (entry['inside_fraction'] or 0):.1f} %"
                for f, entry in by_frequency.items()
            },
        },
        "headline": (
            f"{len(rows)} episodes, fingertip inside the target {inside_fraction:.1%} of the time, "
            f"mean distance to its centre {mean_distance:.3f} m"
        ),
    }
    return TaskResults(rows, log, len(rows), summary)
