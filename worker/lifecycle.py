"""The worker process's life: its liveness beat, and a warm shutdown that stops the running job gracefully.

Celery's warm shutdown (SIGTERM to the worker's main process) waits for the running task, which may train for
days. `install_graceful_stop` makes it stop the job instead: the main process sets a flag shared with its pool
process; the job's heartbeat sees it and sets the training's stop flag (a training writes its checkpoint), and
`worker.tasks.run_job` returns leaving the job running. Once the pool has finished and the worker takes no more
messages, the main process puts the job back in the queue, where the next worker resumes it. Queued from the
pool process instead, the job could come back to this worker before it stopped consuming. Should the main
process die first, the sweep for lost jobs (`worker.recovery`) requeues the job anyway.
"""

from __future__ import annotations

import ctypes
import logging
import os
from collections import deque
from multiprocessing.sharedctypes import RawValue
from pathlib import Path
from typing import Any, ClassVar

from celery import bootsteps
from celery.signals import task_received, worker_shutdown, worker_shutting_down
from sqlalchemy.exc import SQLAlchemyError

from core.liveness import beat_interval_s, liveness_dir, remove_beat, write_beat
from core.queue import RUN_JOB, JobQueue
from worker.app import WorkerApp
from worker.jobs import release, unqueue

logger = logging.getLogger(__name__)

#: Jobs this worker received lately, the ones that its shutdown may have stopped among them; a worker runs one
#: job at a time and holds at most one more message, so a few suffice.
_RECEIVED_KEPT = 8
#: Set in the worker's main process when it shuts down warm. Shared memory that its pool processes inherit
#: (they are forked), and without a lock: it is set in a signal handler, and a killed pool process must not be
#: able to leave a lock held.
_stopping: Any = None
_received: deque[str] = deque(maxlen=_RECEIVED_KEPT)


def install_graceful_stop() -> None:
    """In the worker's main process, before its pool starts: a warm shutdown stops the running job and queues
    it again."""
    global _stopping
    _stopping = RawValue(ctypes.c_bool, False)
    worker_shutting_down.connect(_on_shutting_down, weak=False)
    task_received.connect(_on_task_received, weak=False)
    worker_shutdown.connect(_requeue_stopped_jobs, weak=False)


def worker_stopping() -> bool:
    """Whether this process's worker is shutting down, so that its running job must stop."""
    return _stopping is not None and bool(_stopping.value)


def _on_shutting_down(**_kwargs: Any) -> None:
    # Runs in a signal handler of the main process: sets the flag and nothing else.
    if _stopping is not None:
        _stopping.value = True


def _on_task_received(request: Any, **_kwargs: Any) -> None:
    if request.name == RUN_JOB and request.args:
        _received.append(str(request.args[0]))


def _requeue_stopped_jobs(sender: Any, **_kwargs: Any) -> None:
    """At the end of a warm shutdown, in the main process: queue again the jobs its pool stopped."""
    if not worker_stopping():
        return
    app: WorkerApp = sender.app
    try:
        with app.session_factory()() as session:
            for job_id in dict.fromkeys(_received):
                if not release(session, job_id, worker=sender.hostname):
                    continue
                try:
                    JobQueue(app).enqueue(job_id)
                except Exception:
                    logger.exception("could not queue job %s again; the sweep for lost jobs will", job_id)
                    unqueue(session, job_id)
                else:
                    logger.info("job %s: stopped by this shutdown, queued again", job_id)
    except SQLAlchemyError:
        logger.exception("could not queue the stopped jobs again; the sweep for lost jobs will")


class LivenessBeat(bootsteps.StartStopStep):
    """Rewrite this worker's liveness file (`core.liveness`) every beat; remove it at a graceful stop."""

    requires: ClassVar[set[str]] = {"celery.worker.components:Timer"}

    def __init__(self, worker: Any, **kwargs: Any) -> None:
        super().__init__(worker, **kwargs)
        self.timer_entry: Any = None

    def start(self, worker: Any) -> None:
        app: WorkerApp = worker.app
        arguments = (liveness_dir(app.settings.artifacts_dir), worker.hostname, os.getpid())
        _beat(*arguments)
        interval_s = beat_interval_s(app.settings.worker_down_after_s)
        self.timer_entry = worker.timer.call_repeatedly(interval_s, _beat, arguments, priority=10)

    def stop(self, worker: Any) -> None:
        if self.timer_entry is not None:
            self.timer_entry.cancel()
            self.timer_entry = None
            remove_beat(liveness_dir(worker.app.settings.artifacts_dir), worker.hostname, os.getpid())


def _beat(folder: Path, node: str, pid: int) -> None:
    try:
        write_beat(folder, node, pid)
    except OSError:
        logger.exception("could not write the liveness file in %s; /healthz will report this worker down", folder)
