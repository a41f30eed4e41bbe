"""The worker's Celery app, built from `Settings` by `create_celery` (nothing is connected at import time).

Broker, queues and task options come from `core.queue`, which the API shares to enqueue jobs by name.
"""

from __future__ import annotations

import os
import threading
import weakref
from typing import Any

from celery import Celery
from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from core.db import create_db_engine, create_session_factory
from core.queue import APP_NAME, configure_celery
from core.settings import Settings


class WorkerApp(Celery):
    """A Celery app that knows the simuser settings, and opens the database lazily once per process."""

    def __init__(self, settings: Settings, **kwargs: Any) -> None:
        super().__init__(APP_NAME, **kwargs)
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
    """The app that ``python -m worker`` runs for ``settings``, with the job task of `worker.tasks`."""
    app = WorkerApp(settings, include=["worker.tasks"])
    configure_celery(app, settings)
    return app
