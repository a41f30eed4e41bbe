"""Running a study on this machine (``simuser study``) and comparing its conditions' results (also the worker's
last step of a study job).

A study's folder holds ``conditions/<n>/`` (each condition's evaluation results, numbered in plan order),
``plan.json`` (the plan and where each condition's results are), and what :func:`compare_conditions` writes:
``analysis.json`` (:func:`sim.studies.statistics.analyse`'s result plus the conditions that failed),
``report.html``, ``report.pdf``, ``plots/``, and every trial as ``trials.csv`` and ``trials.parquet`` with a
condition column.
"""

from __future__ import annotations

import json
import multiprocessing
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sim.config import ConfigError
from sim.files import write_atomic
from sim.results import SUMMARY, TRIALS
from sim.studies.report import write_study_report, write_tidy_trials
from sim.studies.spec import Condition, StudyPlan
from sim.studies.statistics import ConditionData, analyse, load_condition

ANALYSIS = "analysis.json"
PLAN = "plan.json"
CONDITIONS = "conditions"


@dataclass(frozen=True)
class ConditionResults:
    """A condition as it ended: its results folder when it succeeded, else the one-line reason it did not."""

    name: str
    parameters: dict[str, float]
    results_dir: Path | None
    error: str | None = None


def compare_conditions(
    out_dir: Path, ended: Sequence[ConditionResults], *, baseline: str | None = None, seed: int = 0
) -> dict[str, Any]:
    """Compare the conditions that succeeded and write the analysis, the report and the tidy trials into
    ``out_dir``; the conditions that did not are listed with their errors. `ConfigError` when fewer than
    two succeeded, since there is nothing to compare."""
    succeeded = [c for c in ended if c.results_dir is not None and (c.results_dir / TRIALS).is_file()]
    failed = {c.name: c.error or "it left no results" for c in ended if c not in succeeded}
    if len(succeeded) < 2:
        reasons = "; ".join(f"{name}: {error}" for name, error in failed.items())
        raise ConfigError(f"{len(succeeded)} of {len(ended)} conditions succeeded, too few to compare ({reasons})")
    data: list[ConditionData] = [
        load_condition(c.name, c.results_dir, c.parameters) for c in succeeded if c.results_dir is not None
    ]
    if baseline is not None and baseline not in {c.name for c in data}:
        baseline = None  # it failed: every pair is compared instead
    out_dir.mkdir(parents=True, exist_ok=True)
    analysis = analyse(data, baseline=baseline, seed=seed)
    analysis["failed_conditions"] = failed
    write_tidy_trials(out_dir, data)
    write_study_report(out_dir, analysis, data)
    text = json.dumps(analysis, indent=2, allow_nan=False)
    write_atomic(out_dir / ANALYSIS, lambda path: path.write_text(text))
    return analysis


ConditionProgress = Callable[[str, str], None]
"""Called with (condition name, what happened: 'started', 'succeeded' or 'failed: <why>')."""


def _evaluate_condition(user: str, out_dir: str, evaluation: dict[str, Any]) -> None:
    """One condition's evaluation, in a process of its own (``simuser study --workers``)."""
    from sim.evaluation import evaluate

    evaluate(
        user,
        Path(out_dir),
        episodes=int(evaluation.get("episodes", 100)),
        rate_hz=evaluation.get("rate_hz"),
        variant=evaluation.get("variant"),
        seed=int(evaluation.get("seed", 0)),
        task_params=local_task_params(evaluation),
    )


def local_task_params(evaluation: dict[str, Any]) -> dict[str, Any]:
    """A condition's task parameters for `sim.evaluation.evaluate`, its device (a file on this machine, as
    ``device.path``) and placement among them."""
    params = dict(evaluation.get("task_params") or {})
    device = evaluation.get("device")
    if device is None:
        return params
    if not isinstance(device, dict) or not isinstance(device.get("path"), str):
        raise ConfigError("device: on the command line, name the device's file as device.path (the API takes an id)")
    params["device_path"] = device["path"]
    for key, param in (("position_m", "device_position_m"), ("euler_deg", "device_euler_deg")):
        if device.get(key) is not None:
            params[param] = device[key]
    if device.get("target_sites"):
        params["target_sites"] = device["target_sites"]
    return params


def run_study(
    plan: StudyPlan, out_dir: Path, *, workers: int = 1, progress: ConditionProgress | None = None
) -> dict[str, Any]:
    """Evaluate every condition of ``plan`` here, ``workers`` at a time in processes of their own, then compare
    them (:func:`compare_conditions`). A condition that fails is reported and left out; the others go on."""
    out_dir.mkdir(parents=True, exist_ok=True)
    folders = {c.name: out_dir / CONDITIONS / str(index) for index, c in enumerate(plan.conditions)}
    record = {**plan.to_mapping(), "folders": {name: str(path.relative_to(out_dir)) for name, path in folders.items()}}
    write_atomic(out_dir / PLAN, lambda path: path.write_text(json.dumps(record, indent=2)))
    report = progress or (lambda name, what: None)
    errors: dict[str, str] = {}
    lock = threading.Lock()

    def ended(condition: Condition, error: BaseException | None) -> None:
        with lock:
            if error is None:
                report(condition.name, "succeeded")
            else:
                errors[condition.name] = f"{type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''}"
                report(condition.name, f"failed: {errors[condition.name]}")

    # Spawned, not forked: the parent may hold torch and MuJoCo state that a fork would copy half-made.
    with ProcessPoolExecutor(max_workers=max(1, workers), mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {}
        for condition in plan.conditions:
            folder = folders[condition.name]
            folder.mkdir(parents=True, exist_ok=True)
            user = str(condition.evaluation["user"])
            futures[pool.submit(_evaluate_condition, user, str(folder), condition.evaluation)] = condition
            report(condition.name, "started")
        for future in as_completed(futures):
            ended(futures[future], future.exception())
    results = [
        ConditionResults(
            c.name,
            c.parameters,
            folders[c.name] if c.name not in errors and (folders[c.name] / SUMMARY).is_file() else None,
            errors.get(c.name),
        )
        for c in plan.conditions
    ]
    seed = int(plan.conditions[0].evaluation.get("seed", 0))
    return compare_conditions(out_dir, results, baseline=plan.baseline, seed=seed)
