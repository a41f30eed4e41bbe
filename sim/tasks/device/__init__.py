"""Operating a designer's device (issue 18), declared: ``task.py`` holds its config and task, ``evaluation.py``
its evaluation, ``plots.py`` its figure."""

from sim.perception import VisionConfig
from sim.tasks.base import TaskEntry, TrialEvents
from sim.tasks.device.task import DEVICE_PREFIX, GOALS, DeviceTask, DeviceTaskConfig

TASK = TaskEntry(
    config_class=DeviceTaskConfig,
    task_class=DeviceTask,
    evaluation=f"{__name__}.evaluation:run_episodes",
    # Colour, to read a display and tell buttons apart, and touch, as choice reaction (§4.3.2).
    default_vision=VisionConfig(channels=("r", "g", "b")),
    default_tactile=True,
    trial_events=TrialEvents(success=("hit",), failure=("wrong_press", "timeout")),
    title="Operating a device",
    job_parameters=(
        "goal",
        "elements",
        "sequence",
        "sequence_length",
        "trials_per_episode",
        "display",
        "stimulus_colours",
        "press_detection",
        "press_travel_fraction",
        "press_force_n",
        "target_values",
        "directions_deg",
        "tilt_fraction",
        "value_tolerance",
        "hold_time_s",
        "trial_timeout_s",
    ),
    takes_devices=True,
)

__all__ = ["DEVICE_PREFIX", "GOALS", "TASK", "DeviceTask", "DeviceTaskConfig"]
