"""Registry of tasks, discovered rather than listed: each task is a folder, ``sim/tasks/<name>/`` (or one of a
package named in ``SIMUSER_TASK_PACKAGES``, see :mod:`sim.registration`), whose ``__init__`` declares it as
``TASK = TaskEntry(...)``.

A task folder holds ``__init__.py`` (the declaration), ``task.py`` (its config dataclass and task class),
``evaluation.py`` (its episodes, trial rows and summary, run by :func:`sim.evaluation.evaluate`),
``results.json`` (its files' columns and keys, :mod:`sim.results`) and, when it draws figures of its own,
``plots.py``. Adding a task touches its folder, its tests and its shipped user, nothing else.
"""

from __future__ import annotations

import dataclasses
import importlib
from typing import Any

from sim.registration import task_modules
from sim.tasks.base import Task, TaskEntry, TaskStep, TrialEvents


def _discover() -> dict[str, TaskEntry]:
    tasks = {}
    for name, package in task_modules().items():
        declared = getattr(importlib.import_module(package), "TASK", None)
        if not isinstance(declared, TaskEntry):
            raise TypeError(f"the task folder {package} declares no TASK = TaskEntry(...) in its __init__")
        tasks[name] = dataclasses.replace(declared, name=name, package=package)
    return tasks


#: Task name -> its declaration, by name.
TASKS: dict[str, TaskEntry] = _discover()


def task_entry(name: str) -> TaskEntry:
    try:
        return TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r}; valid tasks: {', '.join(sorted(TASKS))}") from None


def describe_tasks() -> list[dict[str, Any]]:
    """Every task as `TaskEntry.describe` shows it, by name."""
    return [TASKS[name].describe() for name in sorted(TASKS)]


__all__ = ["TASKS", "Task", "TaskEntry", "TaskStep", "TrialEvents", "describe_tasks", "task_entry"]
