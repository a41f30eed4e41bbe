"""Evaluating a remote-driving user (paper §4.3.3, Fig. 8): one trial per episode.

Besides what every evaluation writes (:mod:`sim.evaluation`; the columns and keys with a line each are in
``results.json``): ``trials.csv`` has a row per episode; ``summary.json`` the fraction of episodes that end
parked (``success_rate``), the same over the episodes whose car starts outside the box
(``parked_at_end_rate_started_outside``: what the user drove; a third start inside it), the times to the first
touch and to park, and the parked fraction of time; ``plots/remote_driving_distances`` the fingertip-to-knob and
car-to-box distances against time, mean and range over the episodes, the box's half length dashed (Fig. 8).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.evaluation import EvaluationRun, TaskResults, effort_summary, mean_or_none
from sim.tasks.remote_driving.plots import plot_distances
from sim.tasks.remote_driving.task import RemoteDrivingTask


def run_episodes(run: EvaluationRun) -> TaskResults:
    env, episodes = run.env, run.episodes
    task = env.task
    assert isinstance(task, RemoteDrivingTask)
    half_box = task.config.target_length_m / 2

    def following() -> dict[str, Any]:
        stick_tilt, car, car_velocity, knob = task.read(env.physics.state)
        return {
            "knob_m": knob, "stick_tilt_rad": stick_tilt, "car_position_m": car, "car_velocity_m_per_s": car_velocity,
            "fingertip_stick_distance_m": float(np.linalg.norm(env.data.site_xpos[env._fingertip] - knob)),
            "car_box_distance_m": abs(car - task.box_position_m),
        }  # fmt: skip

    log = run.step_recorder(integer_keys=("parked",), following=following)
    rows: list[dict[str, Any]] = []
    for episode in range(episodes):
        first_touch = first_parked = None
        parked_steps, steps, effort = 0, 0, 0.0
        car_start = box = 0.0
        parked = False
        for time_s, info in run.episode(episode):
            if info is None:
                car_start, box = task.car_position_m, task.box_position_m
            else:
                steps += 1
                effort += info["effort"]
                parked = bool(info["parked"])
                parked_steps += parked
                if first_touch is None and info["touching_stick"]:
                    first_touch = time_s
                if first_parked is None and parked:
                    first_parked = time_s
            log.record(
                episode,
                0,
                time_s,
                task.track_point(task.box_position_m),
                half_box,
                box_position_m=task.box_position_m,
                parked=int(parked and info is not None),
            )
        rows.append({
            "episode": episode, "car_start_m": car_start, "box_m": box,
            "started_in_box": int(abs(car_start - box) <= half_box),
            "first_touch_s": "" if first_touch is None else first_touch,
            "time_to_park_s": "" if first_parked is None else first_parked,
            "parked_at_end": int(parked), "parked_fraction": parked_steps / max(steps, 1),
            "final_car_box_distance_m": abs(task.car_position_m - task.box_position_m), "effort": effort,
        })  # fmt: skip
        run.episode_done(episode + 1, episodes)

    parked_at_end = float(np.mean([row["parked_at_end"] for row in rows]))
    park_times = [row["time_to_park_s"] for row in rows if row["time_to_park_s"] != ""]
    touch_times = [row["first_touch_s"] for row in rows if row["first_touch_s"] != ""]
    parked_fraction = float(np.mean([row["parked_fraction"] for row in rows]))
    outside = [row for row in rows if not row["started_in_box"]]
    park_times_outside = [row["time_to_park_s"] for row in outside if row["time_to_park_s"] != ""]
    driven = mean_or_none([row["parked_at_end"] for row in outside])
    mean_park_outside = mean_or_none(park_times_outside)
    # A car left of the box drives right (the stick pushed forward), one right of it drives left (pulled back).
    by_direction = {
        direction: {
            "episodes": len(chosen),
            "parked_at_end_rate": mean_or_none([row["parked_at_end"] for row in chosen]),
        }
        for direction, chosen in (
            ("right", [row for row in outside if row["car_start_m"] < row["box_m"]]),
            ("left", [row for row in outside if row["car_start_m"] > row["box_m"]]),
        )
    }
    plot_distances(log, half_box, run.plots_dir)
    mean_park = mean_or_none(park_times)
    summary: dict[str, Any] = {
        "trials": episodes,
        "success_rate": parked_at_end,
        "parked_at_end_rate": parked_at_end,
        "episodes_parked_at_some_point": len(park_times),
        "mean_time_to_park_s": mean_park,
        "episodes_started_outside": len(outside),
        "parked_at_end_rate_started_outside": driven,
        "mean_time_to_park_started_outside_s": mean_park_outside,
        "started_outside_by_direction": by_direction,
        "episodes_touching_the_stick": len(touch_times),
        "mean_time_to_touch_s": mean_or_none(touch_times),
        "parked_fraction": parked_fraction,
        "box_half_length_m": half_box,
        "effort": effort_summary(rows, run.steps, "episode"),
        "figures": {
            "Episodes": str(episodes),
            "Parked at the end": f"{100 * parked_at_end:.1f} %",
            "Mean time to park": "—" if mean_park is None else f"{mean_park:.2f} s ({len(park_times)} episodes)",
            "Parked at the end, car started outside the box": _share(
                {"parked_at_end_rate": driven, "episodes": len(outside)}
            ),
            "Mean time to park, car started outside the box": (
                "—" if mean_park_outside is None else f"{mean_park_outside:.2f} s ({len(park_times_outside)} episodes)"
            ),
            "Parked at the end, car driving right (stick forward)": _share(by_direction["right"]),
            "Parked at the end, car driving left (stick back)": _share(by_direction["left"]),
            "Time parked": f"{100 * parked_fraction:.1f} %",
            "Episodes touching the stick": str(len(touch_times)),
        },
        "headline": (
            f"{episodes} episodes, parked at the end in {parked_at_end:.0%}, "
            + ("never parked" if mean_park is None else f"time to park {mean_park:.2f} s")
        ),
    }
    return TaskResults(rows, log, episodes, summary)


def _share(figures: dict[str, Any]) -> str:
    rate = figures["parked_at_end_rate"]
    return "—" if rate is None else f"{100 * rate:.1f} % of {figures['episodes']} episodes"
