"""The Celery app's configuration, and the worker settings it is built from."""

from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import ValidationError

from core.settings import Settings
from worker.app import RUN_JOB, create_celery


def test_embedded_broker_lives_in_the_data_dir(tmp_path: Path) -> None:
    app = create_celery(Settings(simuser_data_dir=tmp_path))
    assert app.conf.broker_url == f"sqla+sqlite:///{tmp_path / 'broker.sqlite'}"
    assert app.conf.broker_transport_options == {}
    assert (app.conf.task_acks_late, app.conf.task_reject_on_worker_lost) == (True, True)
    assert app.conf.worker_prefetch_multiplier == 1
    assert [queue.name for queue in app.conf.task_queues] == ["cpu", "gpu"]
    assert app.conf.task_default_queue == "cpu"
    assert app.conf.task_ignore_result
    app.close()


def test_redis_broker_keeps_a_job_invisible_beyond_the_hard_time_limit(tmp_path: Path) -> None:
    settings = Settings(
        simuser_data_dir=tmp_path,
        redis_url="redis://cache:6379/3",
        job_soft_time_limit_s=100,
        job_hard_time_limit_s=200,
        redis_key_prefix="team-a:",
    )
    app = create_celery(settings)
    assert app.conf.broker_url == "redis://cache:6379/3"
    assert (app.conf.task_soft_time_limit, app.conf.task_time_limit) == (100, 200)
    assert app.conf.broker_transport_options["visibility_timeout"] > 200
    assert app.conf.broker_transport_options["global_keyprefix"] == "team-a:"
    # The app enqueues by name: building it registers no task and imports no simulator.
    assert RUN_JOB not in app.tasks
    app.close()


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"job_soft_time_limit_s": 10, "job_hard_time_limit_s": 10}, "JOB_HARD_TIME_LIMIT_S must be greater"),
        ({"job_heartbeat_s": 5, "job_lost_after_s": 10}, "JOB_LOST_AFTER_S must be at least three heartbeats"),
        ({"worker_queues": "cpu,tpu"}, "must name queues among cpu, gpu"),
        ({"worker_queues": " , "}, "must name queues among cpu, gpu"),
    ],
)
def test_unsafe_worker_settings_are_refused(tmp_path: Path, fields: dict[str, object], message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        Settings(simuser_data_dir=tmp_path, **fields)


def test_worker_queues_are_normalised(tmp_path: Path) -> None:
    settings = Settings(simuser_data_dir=tmp_path, worker_queues=" gpu, cpu ,gpu")
    assert (settings.worker_queues, settings.worker_queue_names) == ("gpu,cpu", ("gpu", "cpu"))
