"""The worker's Celery app: the queue configuration the API uses, plus the job task."""

from __future__ import annotations

from pathlib import Path

import pytest

from core.queue import JobQueue
from core.settings import Settings
from worker.app import create_celery


@pytest.mark.parametrize("redis_url", [None, "redis://cache:6379/3"])
def test_the_worker_consumes_the_queues_the_api_sends_to(tmp_path: Path, redis_url: str | None) -> None:
    settings = Settings(simuser_data_dir=tmp_path, redis_url=redis_url)
    app, queue = create_celery(settings), JobQueue.from_settings(settings)
    differing = sorted(key for key in app.conf if app.conf[key] != queue.app.conf[key])
    assert differing == ["include"]
    assert list(app.conf.include) == ["worker.tasks"]
    assert app.main == queue.app.main
    app.close()
    queue.close()
