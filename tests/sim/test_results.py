"""The evaluation's result files as a contract: their names, and what each task's trials.csv, trajectories.npz and
summary.json hold (``sim/results.json`` and each task's ``results.json``)."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from core import job_files
from sim import results
from sim.evaluation import STEP_KEYS, evaluate
from sim.results import SHARED_TRAJECTORIES, ResultsSchema
from sim.tasks import TASKS, task_entry

#: Short evaluations of each task's shipped user: enough for every file, a few seconds each.
SHORT = {
    "pointing": {"targets_per_episode": 2},
    "tracking": {"episode_s": 0.5},
    "choice_reaction": {"stimuli_per_episode": 2},
    "remote_driving": {"episode_s": 0.5},
}


def test_core_names_the_result_files_as_sim_does() -> None:
    # core restates sim's names because the API never imports sim; this keeps the two from drifting apart.
    names = ("SUMMARY", "TRIALS", "TRAJECTORIES", "MODEL", "PLOTS", "REPORT_HTML", "REPORT_PDF")
    assert {name: getattr(job_files, name) for name in names} == {name: getattr(results, name) for name in names}


@pytest.mark.parametrize("name", sorted(TASKS))
def test_every_task_documents_each_column_and_key(name: str) -> None:
    schema = task_entry(name).results
    assert schema.trial_columns[0] == "episode" and "effort" in schema.trial_columns
    documented = {**schema.trials, **schema.trajectories, **schema.summary, **schema.optional_summary}
    assert all(isinstance(text, str) and text.endswith(".") for text in documented.values()), name
    assert not set(schema.own_trajectories) & set(SHARED_TRAJECTORIES)
    assert {"trials", "success_rate", "effort", "task_params"} <= set(schema.summary)


def test_the_recorder_writes_the_shared_arrays_the_schema_names() -> None:
    assert set(SHARED_TRAJECTORIES) - set(STEP_KEYS) == {"joint_names", "muscle_names"}


def test_a_summary_that_differs_from_the_schema_is_named() -> None:
    schema = ResultsSchema(trials={}, own_trajectories={}, summary={"a": "A."}, optional_summary={"w": "W."})
    assert schema.summary_mismatch({"a": 1, "w": 2}) is None
    assert schema.summary_mismatch({"b": 1}) == "lacks a; has b"


def matches(schema: ResultsSchema, folder: Path) -> dict[str, Any]:
    with open(folder / results.TRIALS, newline="") as file:
        header = next(csv.reader(file))
    assert tuple(header) == schema.trial_columns
    with np.load(folder / results.TRAJECTORIES) as stored:
        assert set(stored.files) == set(schema.trajectories)
    summary = json.loads((folder / results.SUMMARY).read_text())
    assert schema.summary_mismatch(summary) is None
    return summary


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SHORT))
def test_each_tasks_files_hold_what_its_schema_names(name: str, tmp_path: Path) -> None:
    summary = evaluate(name, tmp_path, episodes=1, rate_hz=20, task_params=SHORT[name])
    assert matches(task_entry(name).results, tmp_path) == json.loads(json.dumps(summary))
    assert summary["task"] == name and SHORT[name].items() <= summary["task_params"].items()


@pytest.mark.slow
def test_two_evaluations_of_one_scene_write_the_same_model_bytes(tmp_path: Path) -> None:
    # Tasks resize their targets at reset; the model is saved as built, so that identical scenes dedupe.
    for seed in (1, 2):
        evaluate("pointing", tmp_path / str(seed), episodes=1, rate_hz=20, seed=seed, task_params=SHORT["pointing"])
    first, second = ((tmp_path / str(seed) / results.MODEL).read_bytes() for seed in (1, 2))
    assert first == second
    trials = [(tmp_path / str(seed) / results.TRIALS).read_text() for seed in (1, 2)]
    assert trials[0] != trials[1]  # other targets, the same scene
