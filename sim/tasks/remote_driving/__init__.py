"""Parking a remote-control car (paper §4.3.3), declared: ``task.py`` holds its config and task,
``evaluation.py`` its evaluation, ``plots.py`` its figure."""

from sim.perception import VisionConfig
from sim.tasks.base import TaskEntry, TrialEvents
from sim.tasks.remote_driving.task import RemoteDrivingConfig, RemoteDrivingTask

TASK = TaskEntry(
    config_class=RemoteDrivingConfig,
    task_class=RemoteDrivingTask,
    evaluation=f"{__name__}.evaluation:run_episodes",
    # The red channel and the frame from 100 ms earlier; touch on the stick (§4.3.3).
    default_vision=VisionConfig(channels=("r",), history_s=0.1),
    default_tactile=True,
    # One trial per episode: parked when time runs out, or not.
    trial_events=TrialEvents(success=("hit",), failure=("timeout",)),
)

__all__ = ["TASK", "RemoteDrivingConfig", "RemoteDrivingTask"]
