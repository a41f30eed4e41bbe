"""Evaluating a user on a device: a trial per press, stimulus or setting.

Besides what every evaluation writes (:mod:`sim.evaluation`; the columns and keys with a line each are in
``results.json``): ``trials.csv`` has a row per trial with the time to operate, the error (wrong element,
missed), the fingertip's peak and mean contact force, the element's travel and the effort; ``summary.json``
the success rate, errors, operate times by element, forces, for ``press_sequence`` the codes entered without
an error, and for press goals Fitts' law of press time against distance and button size with the press time by
distance band; ``plots/press_times`` the press times against the index of difficulty.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from sim.analysis import fit_fitts, shannon_id_bits
from sim.evaluation import EvaluationRun, TaskResults, effort_summary, mean_or_none
from sim.tasks.device.plots import plot_press_times
from sim.tasks.device.task import DeviceTask

PRESS_GOALS = ("press_sequence", "choice_reaction")
DISTANCE_BANDS = 3
"""Quantile bands of distance in the press-time table."""


class _Trial:
    """What one trial gathers, step by step."""

    def __init__(self, task: DeviceTask, fingertip: np.ndarray, started_s: float):
        self.element = task.target
        self.started_s = started_s
        self.distance_m = float(np.linalg.norm(fingertip - task.target_position))
        self.radius_m = task.target_radius_m
        self.sequence = task.sequence_index
        self.forces: list[float] = []
        self.travel = 0.0
        self.effort = 0.0

    def step(self, force_n: float, value: np.ndarray, effort: float) -> None:
        self.forces.append(force_n)
        self.travel = max(self.travel, float(np.max(np.abs(value))))
        self.effort += effort


def run_episodes(run: EvaluationRun) -> TaskResults:
    env, events = run.env, run.task.trial_events
    task = env.task
    assert isinstance(task, DeviceTask)
    goal = task.config.goal
    names = [bound.element.name for bound in task.bound]
    buttons = [bound.element.name for bound in task.buttons]
    state = env.physics.state

    def element_value() -> np.ndarray:
        value = np.zeros(2)
        raw = task.target_element.value(env.physics.state)
        value[: len(raw)] = raw
        return value

    log = run.step_recorder(
        integer_keys=("target_element", "pressed_button"),
        following=lambda: {
            "button_travel": np.array([b.value(env.physics.state)[0] for b in task.buttons]),
            "element_value": element_value(),
        },
    )
    tactile = env.model.sensor("user/fingertip_touch").adr[0]
    rows: list[dict[str, Any]] = []
    for episode in range(run.episodes):
        trial_index = 0
        trial: _Trial | None = None
        trial_point = task.target_position.copy()
        for time_s, info in run.episode(episode):
            target = task.target if info is None else int(info["target_element"])
            pressed = -1 if info is None else int(info["pressed_button"])
            point = task.target_position.copy() if info is None else trial_point
            log.record(
                episode, trial_index, time_s, point, task.bound[target].radius_m, target_element=target,
                pressed_button=pressed, button_force_n=task.button_forces_n.copy(),
            )  # fmt: skip
            if info is None:
                trial = _Trial(task, log.fingertip_position(), 0.0)
            else:
                assert trial is not None
                trial.step(max(float(state.sensordata[tactile]), 0.0), element_value(), info["effort"])
                if events.ended(info):
                    rows.append(_row(episode, trial_index, trial, time_s, info, names, buttons, goal))
                    trial_index += 1
                    trial = _Trial(task, log.fingertip_position(), time_s)
            trial_point = task.target_position.copy()
            log.next_step(
                episode, trial_index, trial_point, task.target_radius_m, target_element=task.target,
                pressed_button=-1, button_force_n=task.button_forces_n.copy(),
            )  # fmt: skip
        run.episode_done(episode + 1, run.episodes)
    summary = _summary(rows, run.steps, task, names, buttons)
    plot_press_times(rows, summary.get("fitts"), run.plots_dir)
    return TaskResults(rows, log, run.episodes, summary)


def _row(
    episode: int, index: int, trial: _Trial, time_s: float, info: dict[str, Any], names: list[str],
    buttons: list[str], goal: str,
) -> dict[str, Any]:  # fmt: skip
    correct = bool(info["hit"])
    pressed = int(info["pressed_button"])
    contact = [force for force in trial.forces if force > 0]
    return {
        "episode": episode,
        "trial": index,
        "sequence": trial.sequence if goal == "press_sequence" else "",
        "element": names[trial.element],
        "operated": buttons[pressed] if pressed >= 0 else "",
        "correct": int(correct),
        "error": "" if correct else ("wrong_element" if info["wrong_press"] else "missed"),
        "operate_time_s": time_s - trial.started_s if correct else "",
        "trial_time_s": time_s - trial.started_s,
        "distance_m": trial.distance_m,
        "element_radius_m": trial.radius_m,
        "id_bits": float(shannon_id_bits(trial.distance_m, 2 * trial.radius_m)),
        "peak_force_n": max(trial.forces, default=0.0),
        "mean_force_n": float(np.mean(contact)) if contact else 0.0,
        "travel": trial.travel,
        "effort": trial.effort,
    }


def _fitts(rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    """Fitts' law over the correct presses, or None when they do not span two groups of distance and size."""
    correct = [row for row in rows if row["correct"]]
    try:
        fit = fit_fitts(
            [row["distance_m"] for row in correct],
            [2 * row["element_radius_m"] for row in correct],
            [row["operate_time_s"] for row in correct],
            [True] * len(correct),
        )
    except ValueError:
        return None
    return {"a_s": fit.a_s, "b_s_per_bit": fit.b_s_per_bit, "r_squared": fit.r_squared, "groups": fit.n_groups,
            "trials": fit.n_trials}  # fmt: skip


def _time_by_distance(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    correct = [row for row in rows if row["correct"]]
    if not correct:
        return []
    distances = np.array([row["distance_m"] for row in correct])
    edges = np.quantile(distances, np.linspace(0, 1, DISTANCE_BANDS + 1))
    bands = []
    for low, high in itertools.pairwise(edges):
        inside = [row for row in correct if low <= row["distance_m"] <= high]
        bands.append({
            "distance_min_m": float(low), "distance_max_m": float(high), "presses": len(inside),
            "mean_operate_time_s": mean_or_none([row["operate_time_s"] for row in inside]),
        })  # fmt: skip
    return bands


def _element_figures(rows: list[dict[str, Any]], name: str) -> dict[str, Any]:
    mine = [row for row in rows if row["element"] == name]
    correct = [row for row in mine if row["correct"]]
    return {"trials": len(mine), "correct": len(correct),
            "mean_operate_time_s": mean_or_none([row["operate_time_s"] for row in correct])}  # fmt: skip


def _summary(
    rows: list[dict[str, Any]], steps: int, task: DeviceTask, names: list[str], buttons: list[str]
) -> dict[str, Any]:
    goal = task.config.goal
    correct = [row for row in rows if row["correct"]]
    rate = len(correct) / len(rows) if rows else 0.0
    mean_time = mean_or_none([row["operate_time_s"] for row in correct])
    touched = [row for row in rows if row["peak_force_n"] > 0]
    wrong = sum(row["error"] == "wrong_element" for row in rows)
    missed = sum(row["error"] == "missed" for row in rows)
    summary: dict[str, Any] = {
        "trials": len(rows),
        "success_rate": rate,
        "goal": goal,
        "device_elements": [
            {"name": b.element.name, "kind": b.element.kind, "radius_m": b.radius_m} for b in task.bound
        ],
        "buttons": buttons,
        "correct": len(correct),
        "wrong_presses": wrong,
        "missed": missed,
        "mean_operate_time_s": mean_time,
        "by_element": {name: _element_figures(rows, name) for name in names},
        "force": {
            "mean_peak_n": mean_or_none([row["peak_force_n"] for row in touched]),
            "mean_n": mean_or_none([row["mean_force_n"] for row in touched]),
        },
        "effort": effort_summary(rows, steps, "trial"),
    }
    figures = {
        "Trials": str(len(rows)),
        "Correct": f"{100 * rate:.1f} %",
        "Wrong element": str(wrong),
        "Missed": str(missed),
        "Mean time to operate (correct)": "—" if mean_time is None else f"{mean_time:.3f} s",
    }
    headline = f"{goal} on {len(names)} element(s): {len(rows)} trials, {rate:.1%} correct"
    if goal == "press_sequence":
        codes: dict[tuple[int, int], bool] = {}
        for row in rows:
            key = (row["episode"], row["sequence"])
            codes[key] = codes.get(key, True) and bool(row["correct"])
        entered = sum(codes.values())
        summary["sequences"] = {"sequences": len(codes), "correct": entered,
                                "success_rate": entered / len(codes) if codes else 0.0}  # fmt: skip
        figures["Sequences entered without an error"] = f"{entered} of {len(codes)}"
        headline += f", {entered} of {len(codes)} sequences entered"
    if goal in PRESS_GOALS:
        summary["fitts"] = _fitts(rows)
        summary["time_by_distance"] = _time_by_distance(rows)
        for band in summary["time_by_distance"]:
            low, high = 100 * band["distance_min_m"], 100 * band["distance_max_m"]
            time_s = band["mean_operate_time_s"]
            figures[f"Press time, {low:.0f}–{high:.0f} cm away"] = (
                "—" if time_s is None else f"{time_s:.3f} s ({band['presses']} presses)"
            )
        if summary["fitts"] is not None:
            fitts = summary["fitts"]
            figures["Fitts' law (press time)"] = (
                f"a = {fitts['a_s']:.3f} s, b = {fitts['b_s_per_bit']:.3f} s/bit, R² = {fitts['r_squared']:.3f}"
            )
    if touched:
        figures["Peak force (mean over trials)"] = f"{summary['force']['mean_peak_n']:.2f} N"
    summary["figures"] = figures
    summary["headline"] = headline + ("" if mean_time is None else f", mean time to operate {mean_time:.3f} s")
    return summary
