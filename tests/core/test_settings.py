"""Settings from the environment, and the values they refuse."""

from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import ValidationError

from core.settings import Settings, SettingsError, load_settings

VARIABLES = ("SIMUSER_DATA_DIR", "DATABASE_URL", "REDIS_URL", "MAX_UPLOAD_BYTES", "PORT", "DEVICE_VALIDATION_TIMEOUT_S")


@pytest.fixture(autouse=True)
def clean_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    for variable in VARIABLES:
        monkeypatch.delenv(variable, raising=False)


def test_defaults_put_sqlite_in_the_absolute_data_dir(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.chdir(tmp_path)
    settings = load_settings()
    assert settings.simuser_data_dir == tmp_path.resolve() / "data"
    assert settings.database_url == f"sqlite:///{tmp_path.resolve() / 'data' / 'simuser.db'}"
    assert settings.artifacts_dir == tmp_path.resolve() / "data" / "artifacts"
    assert (settings.max_upload_bytes, settings.port, settings.redis_url) == (50 * 1024 * 1024, 8000, None)


def test_plain_postgresql_urls_use_psycopg(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DATABASE_URL", "postgresql://simuser:secret@db/simuser")
    settings = load_settings()
    assert settings.database_url == "postgresql+psycopg://simuser:secret@db/simuser"
    assert "secret" not in repr(settings)


@pytest.mark.parametrize(
    ("variable", "value", "message"),
    [
        ("DATABASE_URL", "mysql://db/simuser", "invalid DATABASE_URL: must start with sqlite:/// (a file) or"),
        ("DATABASE_URL", "sqlite:///:memory:", "invalid DATABASE_URL: an in-memory SQLite database would vanish"),
        ("SIMUSER_DATA_DIR", "", "invalid SIMUSER_DATA_DIR: is empty"),
        ("SIMUSER_DATA_DIR", "/", "invalid SIMUSER_DATA_DIR: is the filesystem root"),
        ("REDIS_URL", "http://cache", "invalid REDIS_URL: must start with redis://"),
        ("MAX_UPLOAD_BYTES", "0", "invalid MAX_UPLOAD_BYTES: Input should be greater than or equal to 1"),
        ("MAX_UPLOAD_BYTES", str(51 * 1024 * 1024), "invalid MAX_UPLOAD_BYTES: Input should be less than or equal"),
        ("PORT", "70000", "invalid PORT: Input should be less than or equal to 65535"),
        ("DEVICE_VALIDATION_TIMEOUT_S", "0", "invalid DEVICE_VALIDATION_TIMEOUT_S: Input should be greater than 0"),
    ],
)
def test_unsafe_values_are_refused_naming_the_variable(
    monkeypatch: pytest.MonkeyPatch, variable: str, value: str, message: str
) -> None:
    monkeypatch.setenv(variable, value)
    with pytest.raises(SettingsError) as raised:
        load_settings()
    assert str(raised.value).startswith(message)
    assert "\n" not in str(raised.value)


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
