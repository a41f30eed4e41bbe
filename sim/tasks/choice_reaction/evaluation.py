"""Evaluating a choice-reaction user (paper §4.3.2).

Files, besides what every evaluation writes (:mod:`sim.evaluation`):

- ``trials.csv``: one row per stimulus: ``episode, trial, stimulus`` (index of the button shown,
  left to right), ``colour``, ``pressed`` (the button pressed; -1 for none), ``correct`` (0/1),
  ``timed_out`` (0/1), ``reaction_time_s`` (stimulus onset to the press; empty without a press),
  ``trial_time_s`` (onset to the end of the trial) and ``effort``;
- ``trajectories.npz``: the shared keys (``target_m`` and ``target_radius_m`` are the face and radius
  of the button to press) and per step ``stimulus``, ``pressed_button`` (-1 for none),
  ``button_force_n`` and ``button_depth_m`` (one column per button);
- ``summary.json``: accuracy (correct presses over stimuli, ``success_rate``), wrong presses,
  timeouts, reaction times of the correct presses (mean and by button), and the episode time
  (mean and standard deviation, the paper's 3.94 ± 0.91 s);
- ``plots/reaction_times``: histogram of the correct presses' reaction times, one colour per button.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.evaluation import EvaluationRun, StepRecorder, TaskResults, effort_summary, mean_or_none
from sim.tasks.choice_reaction import TASK
from sim.tasks.choice_reaction.plots import plot_reaction_times
from sim.tasks.choice_reaction.task import BUTTON_COLOURS, ChoiceReactionTask

TRIAL_COLUMNS = (
    "episode", "trial", "stimulus", "colour", "pressed", "correct", "timed_out", "reaction_time_s", "trial_time_s",
    "effort",
)  # fmt: skip


def run_episodes(run: EvaluationRun) -> TaskResults:
    env, events = run.env, TASK.trial_events
    task = env.task
    assert isinstance(task, ChoiceReactionTask)
    colours = list(BUTTON_COLOURS)
    log = StepRecorder(
        env, extra_keys=("stimulus", "pressed_button", "button_force_n", "button_depth_m"),
        integer_keys=("stimulus", "pressed_button"),
    )  # fmt: skip
    rows: list[dict[str, Any]] = []
    episode_times: list[float] = []
    for episode in range(run.episodes):
        trial, onset, effort, time_s = 0, 0.0, 0.0, 0.0
        for time_s, info in run.episode(episode):
            # The step that ends a trial belongs to it, though the screen already shows the next stimulus.
            stimulus = task.stimulus if info is None else int(info["stimulus"])
            pressed = -1 if info is None else int(info["pressed_button"])
            log.record(
                episode, trial, time_s, task.button_faces[stimulus], task.target_radius_m, stimulus=stimulus,
                pressed_button=pressed, button_force_n=task.button_forces_n.copy(),
                button_depth_m=task.button_depths_m(env.physics.state),
            )  # fmt: skip
            if info is None:
                continue
            effort += info["effort"]
            if events.ended(info):
                rows.append({
                    "episode": episode, "trial": trial, "stimulus": stimulus, "colour": colours[stimulus],
                    "pressed": pressed, "correct": int(events.succeeded(info)), "timed_out": int(bool(info["timeout"])),
                    "reaction_time_s": time_s - onset if pressed >= 0 else "", "trial_time_s": time_s - onset,
                    "effort": effort,
                })  # fmt: skip
                trial, onset, effort = trial + 1, time_s, 0.0
        episode_times.append(time_s)
        run.episode_done(episode + 1, run.episodes)

    correct = [row for row in rows if row["correct"]]
    accuracy = len(correct) / len(rows)
    reaction_times = [row["reaction_time_s"] for row in correct]
    mean_reaction = mean_or_none(reaction_times)
    by_button = {}
    for index, colour in enumerate(colours):
        answered = [row for row in correct if row["stimulus"] == index]
        by_button[colour] = {
            "stimuli": sum(row["stimulus"] == index for row in rows),
            "correct": len(answered),
            "mean_reaction_time_s": mean_or_none([row["reaction_time_s"] for row in answered]),
        }
    plot_reaction_times(rows, run.plots_dir)
    summary: dict[str, Any] = {
        "trials": len(rows),
        "success_rate": accuracy,
        "accuracy": accuracy,
        "correct": len(correct),
        "wrong_presses": sum(1 for row in rows if row["pressed"] >= 0 and not row["correct"]),
        "timeouts": sum(row["timed_out"] for row in rows),
        "mean_reaction_time_s": mean_reaction,
        "sd_reaction_time_s": float(np.std(reaction_times)) if reaction_times else None,
        "mean_episode_time_s": float(np.mean(episode_times)),
        "sd_episode_time_s": float(np.std(episode_times)),
        "by_button": by_button,
        "effort": effort_summary(rows, run.steps, "trial"),
        "figures": {
            "Stimuli": str(len(rows)),
            "Accuracy": f"{100 * accuracy:.1f} %",
            "Wrong presses": str(sum(1 for row in rows if row["pressed"] >= 0 and not row["correct"])),
            "Timeouts": str(sum(row["timed_out"] for row in rows)),
            "Mean reaction time (correct)": "—" if mean_reaction is None else f"{mean_reaction:.3f} s",
            "Episode time": f"{np.mean(episode_times):.2f} ± {np.std(episode_times):.2f} s",
        },
        "headline": (
            f"{len(rows)} stimuli, accuracy {accuracy:.1%}, "
            + ("no correct press" if mean_reaction is None else f"mean reaction time {mean_reaction:.3f} s")
            + f", episode time {np.mean(episode_times):.2f} s"
        ),
    }
    return TaskResults(TRIAL_COLUMNS, rows, log, run.episodes, summary)
