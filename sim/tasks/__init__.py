"""Registry of tasks: a name maps to its config class, task class and default perception."""

from __future__ import annotations

from dataclasses import dataclass

from sim.perception import VisionConfig
from sim.tasks.base import Task, TaskStep
from sim.tasks.pointing import PointingConfig, PointingTask


@dataclass(frozen=True)
class TaskEntry:
    config_class: type
    task_class: type
    default_vision: VisionConfig | None
    """Vision the paper gives this task; ``None`` for none."""
    default_tactile: bool


TASKS: dict[str, TaskEntry] = {
    "pointing": TaskEntry(
        config_class=PointingConfig,
        task_class=PointingTask,
        default_vision=VisionConfig(channels=("depth",)),
        default_tactile=False,
    ),
}


def task_entry(name: str) -> TaskEntry:
    try:
        return TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r}; valid tasks: {', '.join(sorted(TASKS))}") from None


__all__ = ["TASKS", "Task", "TaskEntry", "TaskStep", "task_entry"]
