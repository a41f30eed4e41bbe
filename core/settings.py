"""Settings of the API, the workers and the CLI, from the environment (``SIMUSER_DATA_DIR``, ``DATABASE_URL``, ...)."""

from __future__ import annotations

from pathlib import Path
from typing import Self

from pydantic import Field, ValidationError, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

MEBIBYTE = 1024 * 1024
#: ``python -m sim.devices`` refuses larger uploads, and the API holds an upload in memory while it is checked.
MAX_UPLOAD_BYTES_CAP = 50 * MEBIBYTE

#: Drivers the backend ships with; plain ``postgresql://`` URLs are pointed at psycopg 3.
_POSTGRES_ALIASES = ("postgres://", "postgresql://")
_SUPPORTED_DATABASE_PREFIXES = ("sqlite:///", "postgresql+psycopg://")
_REDIS_PREFIXES = ("redis://", "rediss://", "unix://")
#: The queues a worker may consume: CPU machines take ``cpu`` (where jobs go by default), GPU machines ``gpu``.
WORKER_QUEUE_NAMES = ("cpu", "gpu")
_HOUR_S = 3600.0


class SettingsError(ValueError):
    """The environment holds a setting simuser refuses; the message is one readable line."""


class Settings(BaseSettings):
    """Everything the server, the workers and the CLI read from the environment, validated once at start."""

    model_config = SettingsConfigDict(frozen=True, extra="ignore")

    simuser_data_dir: Path = Field(default=Path("./data"), description="Root of the database file and artifacts.")
    database_url: str = Field(default="", repr=False, description="SQLAlchemy URL; empty: SQLite in the data dir.")
    redis_url: str | None = Field(default=None, repr=False, description="Job queue broker; unset: the embedded one.")
    max_upload_bytes: int = Field(
        default=MAX_UPLOAD_BYTES_CAP, ge=1, le=MAX_UPLOAD_BYTES_CAP, description="Largest device upload, in bytes."
    )
    device_validation_timeout_s: float = Field(
        default=60.0, gt=0, le=600, description="Wall-clock limit for checking one upload."
    )
    port: int = Field(default=8000, ge=1, le=65535, description="TCP port of `simuser serve`.")
    host: str = Field(
        default="127.0.0.1",
        description="Address `simuser serve` binds; 0.0.0.0 only in a container published on loopback.",
    )
    redis_key_prefix: str = Field(
        default="simuser:", max_length=64, description="Prefix of every queue key, so that deployments share a Redis."
    )
    job_config_check_timeout_s: float = Field(
        default=60.0, gt=0, le=600, description="Wall-clock limit for checking one training config."
    )
    task_describe_timeout_s: float = Field(
        default=60.0, gt=0, le=600, description="Wall-clock limit for `python -m sim.tasks`, which the API runs once."
    )
    job_soft_time_limit_s: float = Field(
        default=72 * _HOUR_S, gt=0, description="A job still running after this fails, its checkpoint written."
    )
    job_hard_time_limit_s: float = Field(
        default=72 * _HOUR_S + 600, gt=0, description="The worker kills a job still running after this."
    )
    job_max_attempts: int = Field(
        default=3, ge=1, le=100, description="Starts of one job (its worker was lost each time) before it fails."
    )
    job_heartbeat_s: float = Field(
        default=2.0, gt=0, le=60, description="How often a running job saves its progress and looks for a cancel."
    )
    job_lost_after_s: float = Field(
        default=120.0, gt=0, description="A running job silent for this long has lost its worker and is requeued."
    )
    worker_queues: str = Field(
        default="cpu", description="Comma-separated queues `python -m worker` consumes: cpu, gpu or both."
    )
    worker_down_after_s: float = Field(
        default=60.0, gt=0, le=3600, description="/healthz says the worker is down when none was alive for this long."
    )
    replay_idle_s: float = Field(
        default=300.0, gt=0, le=86400, description="A replay viewer no browser has shown for this long stops."
    )
    replay_start_timeout_s: float = Field(
        default=120.0, gt=0, le=600, description="Wall-clock limit for a replay viewer to load its evaluation."
    )
    replay_max_viewers: int = Field(
        default=4, ge=1, le=64, description="Replay viewers running at once (each holds its scene, ~400 MB)."
    )
    max_json_body_bytes: int = Field(
        default=MEBIBYTE,
        ge=1024,
        le=MAX_UPLOAD_BYTES_CAP,
        description="Largest request body of every route but the device upload (413 beyond), read before parsing.",
    )
    quota_active_jobs: int = Field(
        default=10, ge=1, le=100_000, description="A user's queued and running jobs at once (429 beyond)."
    )
    quota_episodes_per_job: int = Field(
        default=1000, ge=1, le=1000, description="Episodes of one evaluation job (the API's own cap is 1,000)."
    )
    quota_training_steps_per_job: int = Field(
        default=100_000_000, ge=1, le=10**9, description="training.total_steps of one training job."
    )
    quota_storage_bytes: int = Field(
        default=20 * 1024**3,
        ge=MEBIBYTE,
        description="What a user's uploads and job files may take; no new job or upload once reached.",
    )
    replay_max_viewers_per_user: int = Field(
        default=2, ge=1, le=64, description="Replay viewers one user may have running at once."
    )

    @field_validator("simuser_data_dir", mode="before")
    @classmethod
    def _named_data_dir(cls, value: object) -> object:
        # An empty variable would otherwise become ".", wherever the process happens to run.
        if isinstance(value, str) and not value.strip():
            raise ValueError("is empty; name the directory for the database and the artifacts")
        return value

    @field_validator("simuser_data_dir")
    @classmethod
    def _absolute_data_dir(cls, value: Path) -> Path:
        # Resolved once so that the server and the CLI agree whatever their working directories.
        resolved = value.expanduser().resolve()
        if resolved == Path(resolved.anchor):
            raise ValueError("is the filesystem root; name a dedicated directory")
        return resolved

    @field_validator("database_url")
    @classmethod
    def _supported_database(cls, value: str) -> str:
        value = value.strip()
        for alias in _POSTGRES_ALIASES:
            if value.startswith(alias):
                value = "postgresql+psycopg://" + value.removeprefix(alias)
        if value and not value.startswith(_SUPPORTED_DATABASE_PREFIXES):
            raise ValueError("must start with sqlite:/// (a file) or postgresql+psycopg://")
        if value.startswith("sqlite:///") and value.removeprefix("sqlite:///") in ("", ":memory:"):
            raise ValueError("an in-memory SQLite database would vanish between connections; name a file")
        return value

    @field_validator("redis_url")
    @classmethod
    def _redis_scheme(cls, value: str | None) -> str | None:
        if value is not None and not value.startswith(_REDIS_PREFIXES):
            raise ValueError("must start with redis://, rediss:// or unix://")
        return value or None

    @field_validator("worker_queues")
    @classmethod
    def _known_queues(cls, value: str) -> str:
        queues = [queue.strip() for queue in value.split(",") if queue.strip()]
        unknown = sorted(set(queues) - set(WORKER_QUEUE_NAMES))
        if not queues or unknown:
            raise ValueError(f"must name queues among {', '.join(WORKER_QUEUE_NAMES)}, comma-separated")
        return ",".join(dict.fromkeys(queues))

    @model_validator(mode="after")
    def _time_limits_in_order(self) -> Self:
        # The hard limit is the backstop for a job that ignores the soft one; the heartbeat must beat the lease.
        if self.job_hard_time_limit_s <= self.job_soft_time_limit_s:
            raise ValueError("JOB_HARD_TIME_LIMIT_S must be greater than JOB_SOFT_TIME_LIMIT_S")
        if self.job_lost_after_s < 3 * self.job_heartbeat_s:
            raise ValueError("JOB_LOST_AFTER_S must be at least three heartbeats (3 * JOB_HEARTBEAT_S)")
        return self

    @model_validator(mode="after")
    def _default_database_in_data_dir(self) -> Self:
        if not self.database_url:
            # The model is frozen; this is its one derived default, set while it is being built.
            object.__setattr__(self, "database_url", f"sqlite:///{self.simuser_data_dir / 'simuser.db'}")
        return self

    @property
    def artifacts_dir(self) -> Path:
        """Where uploaded devices and job outputs are stored."""
        return self.simuser_data_dir / "artifacts"

    @property
    def worker_queue_names(self) -> tuple[str, ...]:
        """`worker_queues` as a tuple."""
        return tuple(self.worker_queues.split(","))


def load_settings() -> Settings:
    """Read the settings from the environment, or raise `SettingsError` naming the first bad variable."""
    try:
        return Settings()
    except ValidationError as exc:
        error = exc.errors()[0]
        variable = str(error["loc"][0]).upper() if error["loc"] else "settings"
        message = str(error["msg"]).removeprefix("Value error, ")
        raise SettingsError(f"invalid {variable}: {message}") from None
