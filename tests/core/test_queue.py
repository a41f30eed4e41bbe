"""The job queue the API and the workers share: its broker, queues and options, and enqueueing by task name."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from core.queue import RUN_JOB, JobQueue
from core.settings import Settings


def test_embedded_broker_lives_in_the_data_dir(tmp_path: Path) -> None:
    queue = JobQueue.from_settings(Settings(simuser_data_dir=tmp_path))
    conf = queue.app.conf
    assert conf.broker_url == f"sqla+sqlite:///{tmp_path / 'broker.sqlite'}"
    assert conf.broker_transport_options == {}
    assert (conf.task_acks_late, conf.task_reject_on_worker_lost) == (True, True)
    assert conf.worker_prefetch_multiplier == 1
    assert [queue.name for queue in conf.task_queues] == ["cpu", "gpu"]
    assert conf.task_default_queue == "cpu"
    assert conf.task_ignore_result
    queue.close()


def test_redis_broker_keeps_a_job_invisible_beyond_the_hard_time_limit(tmp_path: Path) -> None:
    settings = Settings(
        simuser_data_dir=tmp_path,
        redis_url="redis://cache:6379/3",
        job_soft_time_limit_s=100,
        job_hard_time_limit_s=200,
        redis_key_prefix="team-a:",
    )
    queue = JobQueue.from_settings(settings)
    conf = queue.app.conf
    assert conf.broker_url == "redis://cache:6379/3"
    assert (conf.task_soft_time_limit, conf.task_time_limit) == (100, 200)
    assert conf.broker_transport_options["visibility_timeout"] > 200
    assert conf.broker_transport_options["global_keyprefix"] == "team-a:"
    # The API's queue enqueues by name: it registers no task and imports no simulator.
    assert RUN_JOB not in queue.app.tasks
    queue.close()


def test_enqueue_sends_the_job_task_by_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    queue = JobQueue.from_settings(Settings(simuser_data_dir=tmp_path))
    sent: list[tuple[str, dict[str, Any]]] = []
    monkeypatch.setattr(queue.app, "send_task", lambda name, **options: sent.append((name, options)))
    queue.enqueue("job-1")
    queue.enqueue("job-2", queue="gpu")
    assert sent == [
        (RUN_JOB, {"args": ["job-1"], "queue": "cpu"}),
        (RUN_JOB, {"args": ["job-2"], "queue": "gpu"}),
    ]
    queue.close()
