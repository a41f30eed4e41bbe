"""The Celery app, built from `Settings` by `create_celery` (nothing is connected at import time).

The broker is Redis when ``REDIS_URL`` is set, else kombu's SQLAlchemy transport on a SQLite file in the
data directory, which needs no server. The database, not a result backend, is the source of truth for jobs.
"""

from __future__ import annotations

import os
import threading
import weakref
from typing import Any

from celery import Celery
from kombu import Queue
from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from core.db import create_db_engine, create_session_factory
from core.settings import WORKER_QUEUE_NAMES, Settings

#: The one task: run the job with this id.
RUN_JOB = "worker.run_job"
#: Where jobs go unless a GPU worker should take them.
DEFAULT_QUEUE = "cpu"
#: Redis hands an unacknowledged job to another worker after its visibility timeout; that must not happen
#: while the first worker may still run the job, so the timeout exceeds the hard time limit by this margin.
VISIBILITY_MARGIN_S = 3600.0
EMBEDDED_BROKER_FILE = "broker.sqlite"


def broker_url(settings: Settings) -> str:
    """``settings.redis_url``, or the embedded broker's SQLite file in the data directory."""
    if settings.redis_url:
        return settings.redis_url
    return f"sqla+sqlite:///{settings.simuser_data_dir / EMBEDDED_BROKER_FILE}"


class WorkerApp(Celery):
    """A Celery app that knows the simuser settings, and opens the database lazily once per process."""

    def __init__(self, settings: Settings, **kwargs: Any) -> None:
        super().__init__("simuser", **kwargs)
        self.settings = settings
        self._lock = threading.Lock()
        self._engine: Engine | None = None
        self._session_factory: sessionmaker[Session] | None = None
        # A pool process must not use connections it inherited from the worker's main process.
        forget = weakref.WeakMethod(self._forget_database)
        os.register_at_fork(after_in_child=lambda: (method := forget()) and method())

    def session_factory(self) -> sessionmaker[Session]:
        """Sessions on this process's own engine, created on first use."""
        with self._lock:
            if self._session_factory is None:
                self._engine = create_db_engine(self.settings)
                self._session_factory = create_session_factory(self._engine)
            return self._session_factory

    def _forget_database(self) -> None:
        if self._engine is not None:
            self._engine.dispose(close=False)
        self._lock = threading.Lock()
        self._engine = self._session_factory = None

    def close(self) -> None:
        """Close the broker connections and this process's database engine."""
        super().close()
        with self._lock:
            if self._engine is not None:
                self._engine.dispose()
            self._engine = self._session_factory = None


def create_celery(settings: Settings) -> WorkerApp:
    """The app for ``settings``: the API enqueues with it, ``python -m worker`` runs it."""
    settings.simuser_data_dir.mkdir(parents=True, exist_ok=True)
    embedded = settings.redis_url is None
    app = WorkerApp(settings, broker=broker_url(settings), include=["worker.tasks"])
    transport_options: dict[str, Any] = {}
    if not embedded:
        transport_options = {
            "visibility_timeout": settings.job_hard_time_limit_s + VISIBILITY_MARGIN_S,
            "global_keyprefix": settings.redis_key_prefix,
        }
    app.conf.update(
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
    return app


def enqueue_job(app: Celery, job_id: str, queue: str = DEFAULT_QUEUE) -> None:
    """Send ``run_job(job_id)``; call it only after the job's row is committed."""
    app.send_task(RUN_JOB, args=[job_id], queue=queue)
