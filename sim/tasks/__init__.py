"""Registry of tasks: a name maps to its config class, task class and default perception."""

from __future__ import annotations

from dataclasses import dataclass

from sim.perception import VisionConfig
from sim.tasks.base import Task, TaskStep
from sim.tasks.choice_reaction import ChoiceReactionConfig, ChoiceReactionTask
from sim.tasks.pointing import PointingConfig, PointingTask
from sim.tasks.remote_driving import RemoteDrivingConfig, RemoteDrivingTask
from sim.tasks.tracking import TrackingConfig, TrackingTask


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
    "tracking": TaskEntry(
        config_class=TrackingConfig,
        task_class=TrackingTask,
        # Depth, and the depth frame from 100 ms earlier to perceive the target's motion (§4.3.1).
        default_vision=VisionConfig(channels=("depth",), history_s=0.1),
        default_tactile=False,
    ),
    "remote_driving": TaskEntry(
        config_class=RemoteDrivingConfig,
        task_class=RemoteDrivingTask,
        # The red channel and the frame from 100 ms earlier; touch on the stick (§4.3.3).
        default_vision=VisionConfig(channels=("r",), history_s=0.1),
        default_tactile=True,
    ),
    "choice_reaction": TaskEntry(
        config_class=ChoiceReactionConfig,
        task_class=ChoiceReactionTask,
        # Colour to tell the stimulus and the buttons apart, and touch (§4.3.2).
        default_vision=VisionConfig(channels=("r", "g", "b")),
        default_tactile=True,
    ),
}


def task_entry(name: str) -> TaskEntry:
    try:
        return TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r}; valid tasks: {', '.join(sorted(TASKS))}") from None


__all__ = ["TASKS", "Task", "TaskEntry", "TaskStep", "task_entry"]
