"""Mid-air pointing (paper §4.2), declared: ``task.py`` holds its config and task, ``evaluation.py`` its
evaluation, ``plots.py`` its figures."""

from sim.perception import VisionConfig
from sim.tasks.base import TaskEntry, TrialEvents
from sim.tasks.pointing.task import DEVICE_PREFIX, TARGET_SITE_PREFIX, PointingConfig, PointingTask, shaped_reward

TASK = TaskEntry(
    config_class=PointingConfig,
    task_class=PointingTask,
    evaluation=f"{__name__}.evaluation:run_episodes",
    default_vision=VisionConfig(channels=("depth",)),
    default_tactile=False,
    trial_events=TrialEvents(success=("hit",), failure=("timeout",)),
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
)

__all__ = ["DEVICE_PREFIX", "TARGET_SITE_PREFIX", "TASK", "PointingConfig", "PointingTask", "shaped_reward"]
