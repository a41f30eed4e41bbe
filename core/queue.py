"""The job queue as the API and the workers share it: broker, queue names, the job task's name, its options.

The broker is Redis when ``REDIS_URL`` is set, else kombu's SQLAlchemy transport on a SQLite file in the
data directory, which needs no server. The database, not a result backend, is the source of truth for jobs.
The API enqueues with `JobQueue`, by task name: it never imports the worker's task code (or `sim`).
"""

from __future__ import annotations

from typing import Any

from celery import Celery, group
from kombu import Queue

from core.settings import WORKER_QUEUE_NAMES, Settings

#: The one task: run the job with this id.
RUN_JOB = "worker.run_job"
#: Where jobs go unless a GPU worker should take them.
DEFAULT_QUEUE = "cpu"
#: Redis hands an unacknowledged job to another worker after its visibility timeout; that must not happen
#: while the first worker may still run the job, so the timeout exceeds the hard time limit by this margin.
VISIBILITY_MARGIN_S = 3600.0
EMBEDDED_BROKER_FILE = "broker.sqlite"
#: The Celery app's name, the same in the API and in the workers.
APP_NAME = "simuser"


def broker_url(settings: Settings) -> str:
    """``settings.redis_url``, or the embedded broker's SQLite file in the data directory."""
    if settings.redis_url:
        return settings.redis_url
    return f"sqla+sqlite:///{settings.simuser_data_dir / EMBEDDED_BROKER_FILE}"


def configure_celery(app: Celery, settings: Settings) -> None:
    """Point ``app`` at the broker of ``settings`` with the options that the API and the workers must agree on."""
    settings.simuser_data_dir.mkdir(parents=True, exist_ok=True)
    embedded = settings.redis_url is None
    transport_options: dict[str, Any] = {}
    if not embedded:
        transport_options = {
            "visibility_timeout": settings.job_hard_time_limit_s + VISIBILITY_MARGIN_S,
            "global_keyprefix": settings.redis_key_prefix,
        }
    app.conf.update(
        broker_url=broker_url(settings),
        # The SQLAlchemy transport hands its options to create_engine, so it gets none.
        broker_transport_options=transport_options,
        broker_connection_retry_on_startup=True,
        task_ignore_result=True,
        task_acks_late=True,
        task_reject_on_worker_lost=True,
        worker_prefetch_multiplier=1,
        # A broker hiccup must not kill a day of training: a redelivered message finds the job held and is dropped.
        worker_cancel_long_running_tasks_on_connection_loss=False,
        task_soft_time_limit=settings.job_soft_time_limit_s,
        task_time_limit=settings.job_hard_time_limit_s,
        task_queues=[Queue(name, routing_key=name) for name in WORKER_QUEUE_NAMES],
        task_default_queue=DEFAULT_QUEUE,
        task_default_routing_key=DEFAULT_QUEUE,
        task_serializer="json",
        accept_content=["json"],
        # Remote control and events need broadcast, which the embedded transport lacks.
        worker_enable_remote_control=not embedded,
    )


class JobQueue:
    """Sends `RUN_JOB` by name through a Celery app that registers no task."""

    def __init__(self, app: Celery) -> None:
        self.app = app

    @classmethod
    def from_settings(cls, settings: Settings) -> JobQueue:
        """A queue on its own Celery app for ``settings`` (what the API holds); nothing connects until it sends."""
        app = Celery(APP_NAME)
        configure_celery(app, settings)
        return cls(app)

    def enqueue(self, job_id: str, queue: str = DEFAULT_QUEUE) -> None:
        """Send ``run_job(job_id)``; call it only after the job's row is committed."""
        self.app.send_task(RUN_JOB, args=[job_id], queue=queue)

    def enqueue_all(self, job_ids: list[str], queue: str = DEFAULT_QUEUE) -> None:
        """Send ``run_job`` for each of ``job_ids`` as one Celery group, so that every worker consuming the queue
        takes a share (a study's conditions); call it only after the jobs' rows are committed."""
        group(self.app.signature(RUN_JOB, args=[job_id], queue=queue) for job_id in job_ids).apply_async()

    def close(self) -> None:
        """Close the app's broker connections."""
        self.app.close()
