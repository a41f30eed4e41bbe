"""Settings from the environment, and the values they refuse."""

from __future__ import annotations

from pathlib import Path

import pytest

from core.settings import SettingsError, load_settings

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
