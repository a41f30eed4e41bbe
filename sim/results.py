"""An evaluation's folder as a contract: its files by name, and what each task's files hold.

:func:`sim.evaluation.evaluate` writes these files and the replay viewer, the worker and the API read them
(``core.job_files`` restates the names for the API, which never imports ``sim``; a test keeps them equal).

What ``trials.csv``, ``trajectories.npz`` and ``summary.json`` hold is written down as JSON with a line on each
column and key: ``results.json`` beside this module for what every task's files share, and
``sim/tasks/<task>/results.json`` for the task's own (:class:`ResultsSchema`). The writer refuses results that
differ from it, and the tests of the viewer and the worker read it rather than restate it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any

TRIALS = "trials.csv"
TRAJECTORIES = "trajectories.npz"
MODEL = "model.mjb"
"""The compiled scene, for replay."""
SUMMARY = "summary.json"
PLOTS = "plots"
"""The folder of the figures, each as ``<name>.svg`` and ``<name>.png``."""
REPORT_HTML = "report.html"
REPORT_PDF = "report.pdf"
TRIALS_PARQUET = "trials.parquet"
"""A design study's trials of all its conditions, beside the same table as ``TRIALS``."""

SCHEMA = "results.json"
"""The file, in a task's folder, that names its columns and keys (the shared ones beside this module)."""
_SHARED = Path(__file__).with_name(SCHEMA)
SHARED_TRAJECTORIES: dict[str, str] = json.loads(_SHARED.read_text())["trajectories"]
"""The arrays of every task's ``trajectories.npz``."""


@dataclass(frozen=True)
class ResultsSchema:
    """The columns of a task's ``trials.csv`` and the keys of its ``trajectories.npz`` and ``summary.json``,
    each with a line that says what it holds."""

    trials: dict[str, str]
    """The columns of ``trials.csv``, in order."""
    own_trajectories: dict[str, str]
    """The task's own arrays of ``trajectories.npz``, besides those every task's has."""
    summary: dict[str, str]
    """The keys every ``summary.json`` of the task has: the shared ones and the task's."""
    optional_summary: dict[str, str]
    """Keys it has only sometimes (``warnings`` when MuJoCo warned, ...)."""

    @classmethod
    def load(cls, task_schema: Traversable) -> ResultsSchema:
        shared, own = (json.loads(path.read_text()) for path in (_SHARED, task_schema))
        return cls(
            trials=own["trials"],
            own_trajectories=own["trajectories"],
            summary={**shared["summary"], **own["summary"]},
            optional_summary={**shared["optional_summary"], **own["optional_summary"]},
        )

    @property
    def trajectories(self) -> dict[str, str]:
        """Every array of ``trajectories.npz``: the shared ones, then the task's."""
        return {**SHARED_TRAJECTORIES, **self.own_trajectories}

    @property
    def trial_columns(self) -> tuple[str, ...]:
        return tuple(self.trials)

    def summary_mismatch(self, summary: dict[str, Any]) -> str | None:
        """What keeps ``summary`` from matching: the keys it lacks and those the schema does not name."""
        missing = [key for key in self.summary if key not in summary]
        unknown = [key for key in summary if key not in self.summary and key not in self.optional_summary]
        problems = [f"lacks {', '.join(missing)}" if missing else "", f"has {', '.join(unknown)}" if unknown else ""]
        return "; ".join(problem for problem in problems if problem) or None
