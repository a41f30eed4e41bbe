"""Evaluating a choice-reaction user (paper §4.3.2): a trial per stimulus, from its onset to a press or the
timeout.

Besides what every evaluation writes (:mod:`sim.evaluation`; the columns and keys with a line each are in
``results.json``): ``trials.csv`` has a row per stimulus; ``summary.json`` the accuracy (correct presses over
stimuli, ``success_rate``), wrong presses, timeouts, the reaction times of the correct presses (mean and by
button) and the episode time (mean and standard deviation, the paper's 3.94 ± 0.91 s); ``plots/reaction_times``
a histogram of the correct presses' reaction times, one colour per button.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.evaluation import EvaluationRun, TaskResults, effort_summary, mean_or_none
from sim.tasks.choice_reaction.plots import plot_reaction_times
from sim.tasks.choice_reaction.task import BUTTON_COLOURS, ChoiceReactionTask


def run_episodes(run: EvaluationRun) -> TaskResults:
    env, events = run.env, run.task.trial_events
    task = env.task
    assert isinstance(task, ChoiceReactionTask)
    colours = list(BUTTON_COLOURS)
    log = run.step_recorder(
        integer_keys=("stimulus", "pressed_button"),
        following=lambda: {"button_depth_m": task.button_depths_m(env.physics.state)},
    )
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
            )  # fmt: skip
            if info is not None:
                effort += info["effort"]
                if events.ended(info):
                    rows.append({
                        "episode": episode, "trial": trial, "stimulus": stimulus, "colour": colours[stimulus],
                        "pressed": pressed, "correct": int(events.succeeded(info)),
                        "timed_out": int(bool(info["timeout"])),
                        "reaction_time_s": time_s - onset if pressed >= 0 else "", "trial_time_s": time_s - onset,
                        "effort": effort,
                    })  # fmt: skip
                    trial, onset, effort = trial + 1, time_s, 0.0
            # The samples inside the next step: its trial, the stimulus on the screen, no press yet.
            log.next_step(
                episode, trial, task.button_faces[task.stimulus], task.target_radius_m, stimulus=task.stimulus,
                pressed_button=-1, button_force_n=task.button_forces_n.copy(),
            )  # fmt: skip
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
    return TaskResults(rows, log, run.episodes, summary)
