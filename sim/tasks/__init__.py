"""Registry of tasks: a name maps to its config class, task class and default perception."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sim.perception import VisionConfig
from sim.registration import ENV_IDS
from sim.schema import config_schema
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
    title: str = ""
    """The task's name for people."""
    job_parameters: tuple[str, ...] = ()
    """Fields of ``config_class`` an evaluation job may set instead of the trained user's values."""
    takes_devices: bool = False
    """Whether an evaluation may place a designer's device in the scene (its ``target*`` sites as targets)."""

    def describe(self, name: str) -> dict[str, Any]:
        """What the platform shows of the task (``python -m sim.tasks``): its parameters as JSON Schema, those
        a job may set, and its variants."""
        parameters = config_schema(self.config_class)
        variants = parameters["properties"].get("variant", {}).get("enum", [])
        return {
            "name": name,
            "title": self.title or name.replace("_", " ").capitalize(),
            "env_id": ENV_IDS[name],
            "description": parameters["description"],
            "parameters": parameters,
            "job_parameters": config_schema(self.config_class, self.job_parameters),
            "variants": variants,
            "takes_devices": self.takes_devices,
        }


TASKS: dict[str, TaskEntry] = {
    "pointing": TaskEntry(
        config_class=PointingConfig,
        task_class=PointingTask,
        default_vision=VisionConfig(channels=("depth",)),
        default_tactile=False,
        title="Pointing",
        job_parameters=(
            "dwell_time_s",
            "trial_timeout_s",
            "targets_per_episode",
            "target_radius_min_m",
            "target_radius_max_m",
            "iso_target_count",
            "iso_target_radius_m",
            "iso_circle_radius_m",
        ),
        takes_devices=True,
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


def describe_tasks() -> list[dict[str, Any]]:
    """Every task as `TaskEntry.describe` shows it, by name."""
    return [TASKS[name].describe(name) for name in sorted(TASKS)]


__all__ = ["TASKS", "Task", "TaskEntry", "TaskStep", "describe_tasks", "task_entry"]
