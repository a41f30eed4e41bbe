"""Tracking (paper §4.3.1), declared: ``task.py`` holds its config and task, ``evaluation.py`` its evaluation,
``plots.py`` its figure."""

from sim.perception import VisionConfig
from sim.tasks.base import TaskEntry
from sim.tasks.tracking.task import TrackingConfig, TrackingTask

TASK = TaskEntry(
    config_class=TrackingConfig,
    task_class=TrackingTask,
    evaluation=f"{__name__}.evaluation:run_episodes",
    # Depth, and the depth frame from 100 ms earlier to perceive the target's motion (§4.3.1).
    default_vision=VisionConfig(channels=("depth",), history_s=0.1),
    default_tactile=False,
    # No trials: the user follows one target for the whole episode.
)

__all__ = ["TASK", "TrackingConfig", "TrackingTask"]
