"""Choice reaction (paper §4.3.2), declared: ``task.py`` holds its config and task, ``evaluation.py`` its
evaluation, ``plots.py`` its figure."""

from sim.perception import VisionConfig
from sim.tasks.base import TaskEntry, TrialEvents
from sim.tasks.choice_reaction.task import BUTTON_COLOURS, ChoiceReactionConfig, ChoiceReactionTask

TASK = TaskEntry(
    config_class=ChoiceReactionConfig,
    task_class=ChoiceReactionTask,
    evaluation=f"{__name__}.evaluation:run_episodes",
    # Colour to tell the stimulus and the buttons apart, and touch (§4.3.2).
    default_vision=VisionConfig(channels=("r", "g", "b")),
    default_tactile=True,
    trial_events=TrialEvents(success=("hit",), failure=("wrong_press", "timeout")),
)

__all__ = ["BUTTON_COLOURS", "TASK", "ChoiceReactionConfig", "ChoiceReactionTask"]
