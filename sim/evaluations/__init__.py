"""Evaluations of the tasks beyond pointing, one module each; :func:`sim.evaluation.evaluate`
hands a user of one of these tasks to :func:`evaluate_task`."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sim.evaluations import choice_reaction, remote_driving, tracking
from sim.evaluations.common import Progress, TaskEpisodes, check_options, full_summary, user_env, write_results
from sim.monitor import EpisodeMonitor

if TYPE_CHECKING:
    from sim.evaluation import User

#: Task name -> its evaluation.
TASK_EVALUATIONS: dict[str, TaskEpisodes] = {
    "tracking": tracking.run_episodes,
    "remote_driving": remote_driving.run_episodes,
    "choice_reaction": choice_reaction.run_episodes,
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
    progress: Progress | None = None,
    stop: threading.Event | None = None,
) -> dict[str, Any]:
    """Evaluate ``user`` on its task; the files written are described in the task's module.

    ``task_params`` override the trained task parameters; ``progress`` is called with (episodes
    done, episodes in all) after each episode; setting ``stop`` ends the evaluation at the next step
    with :class:`sim.monitor.EvaluationStopped`.
    """
    try:
        run_episodes = TASK_EVALUATIONS[user.config.task]
    except KeyError:
        valid = ", ".join(["pointing", *sorted(TASK_EVALUATIONS)])
        raise ValueError(f"no evaluation for task {user.config.task!r}; evaluated tasks: {valid}") from None
    check_options(user, episodes, variant)
    env = user_env(user, rate_hz, **(task_params or {}))
    try:
        with EpisodeMonitor(env.model, env.data, episodes, stop) as monitor:
            results = run_episodes(user, env, episodes=episodes, seed=seed, progress=progress, monitor=monitor,
                                   plots_dir=out_dir / "plots")  # fmt: skip
    finally:
        env.close()
    summary = full_summary(user, rate_hz, seed, results, monitor.summary())
    write_results(out_dir, env, results, summary, device_preview)
    return summary
