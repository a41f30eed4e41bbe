"""Evaluations of the tasks beyond pointing, one module each; :func:`sim.evaluation.evaluate`
hands a user of one of these tasks to :func:`evaluate_task`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sim.evaluations import choice_reaction, remote_driving, tracking

if TYPE_CHECKING:
    from sim.evaluation import User

#: Task name -> its evaluation, called with the arguments of :func:`evaluate_task`.
TASK_EVALUATIONS: dict[str, Callable[..., dict[str, Any]]] = {
    "tracking": tracking.evaluate,
    "remote_driving": remote_driving.evaluate,
    "choice_reaction": choice_reaction.evaluate,
}


def evaluate_task(
    user: User,
    out_dir: Path,
    *,
    episodes: int,
    rate_hz: float,
    seed: int,
    variant: str | None = None,
    task_params: dict[str, Any] | None = None,
    device_preview: Path | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Evaluate ``user`` on its task; the files written are described in the task's module.

    ``task_params`` override the trained task parameters; ``progress`` is called with (episodes
    done, episodes in all) after each episode.
    """
    try:
        run = TASK_EVALUATIONS[user.config.task]
    except KeyError:
        valid = ", ".join(["pointing", *sorted(TASK_EVALUATIONS)])
        raise ValueError(f"no evaluation for task {user.config.task!r}; evaluated tasks: {valid}") from None
    return run(
        user,
        out_dir,
        episodes=episodes,
        rate_hz=rate_hz,
        seed=seed,
        variant=variant,
        task_params=task_params or {},
        device_preview=device_preview,
        progress=progress,
    )
