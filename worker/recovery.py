"""Recovery of jobs whose worker died: a worker step that requeues running jobs gone silent (and finishes
cancelling ones).

A broker gives an unacknowledged message back when the connection of a dead worker closes, or, for Redis,
after its visibility timeout, which exceeds the hard time limit (hours); the embedded broker never does
after a SIGKILL. The job rows' heartbeats tell sooner and for every broker, so each worker's main process
sweeps them. A requeued training job resumes from its last checkpoint. A study whose conditions have all ended
but that no worker took is sent again.
"""

from __future__ import annotations

import logging
from typing import Any, ClassVar

from celery import bootsteps
from sqlalchemy.exc import SQLAlchemyError

from core import studies
from core.queue import JobQueue
from worker.app import WorkerApp
from worker.jobs import finish_lost_cancellations, requeue_lost_jobs, unqueue
from worker.lifecycle import worker_stopping

logger = logging.getLogger(__name__)


class LostJobSweeper(bootsteps.StartStopStep):
    """Every half of ``job_lost_after_s``, recover the jobs whose heartbeat is older than that."""

    requires: ClassVar[set[str]] = {"celery.worker.components:Timer"}

    def __init__(self, worker: Any, **kwargs: Any) -> None:
        super().__init__(worker, **kwargs)
        self.timer_entry: Any = None

    def start(self, worker: Any) -> None:
        app: WorkerApp = worker.app
        interval_s = app.settings.job_lost_after_s / 2
        arguments = (app, worker.hostname)
        self.timer_entry = worker.timer.call_repeatedly(interval_s, sweep_lost_jobs, arguments, priority=10)

    def stop(self, worker: Any) -> None:
        if self.timer_entry is not None:
            self.timer_entry.cancel()
            self.timer_entry = None


def sweep_lost_jobs(app: WorkerApp, node: str) -> None:
    """One sweep by worker ``node``: requeue silent jobs and send their messages, finish silent cancelling ones;
    a failure is logged and retried next time.

    While ``node`` shuts down, its own stopped job may fall silent (its pool winds down, writes a checkpoint)
    before the shutdown gives it back; the sweep spares it, so that the stop does not count as a lost start.
    """
    settings = app.settings
    sparing = node if worker_stopping() else None
    queue = JobQueue(app)
    try:
        with app.session_factory()() as session:
            job_ids = requeue_lost_jobs(
                session,
                lost_after_s=settings.job_lost_after_s,
                max_attempts=settings.job_max_attempts,
                sparing=sparing,
            )
            for job_id in job_ids:
                try:
                    queue.enqueue(job_id)
                except Exception:
                    logger.exception("could not requeue job %s; the next sweep tries again", job_id)
                    unqueue(session, job_id)
            finish_lost_cancellations(session, lost_after_s=settings.job_lost_after_s)
            for study_id in studies.waiting_studies(session, idle_s=settings.job_lost_after_s):
                # Its last condition ended long ago, yet no worker took the study: its message was lost.
                logger.warning("study %s: its conditions have ended; sending it again", study_id)
                try:
                    queue.enqueue(study_id)
                except Exception:
                    logger.exception("could not send study %s; the next sweep tries again", study_id)
    except SQLAlchemyError:
        logger.exception("the sweep for lost jobs could not reach the database")
