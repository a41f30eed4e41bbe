"""Pydantic models at the REST boundary: what the API takes and returns."""

from __future__ import annotations

import re
from datetime import datetime
from enum import StrEnum
from typing import Annotated, Any, Literal, Self
from uuid import UUID

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from backend.models import JobKind, JobStatus


class ErrorOut(BaseModel):
    """Every error response: one readable line."""

    detail: str


class HealthOut(BaseModel):
    """The server is up and its database answers."""

    status: Literal["ok"] = "ok"
    database: Literal["ok"] = "ok"


class DeviceSummary(BaseModel):
    """What the compiled device contains (as ``python -m sim.devices`` reports it)."""

    model_config = ConfigDict(frozen=True)

    bodies: int = Field(description="Bodies, the world body not counted.")
    geoms: int = Field(description="Geoms, planes included.")
    sites: list[str] = Field(description="Names of the named sites, in model order.")
    joints: int = Field(description="Joints of any type.")
    meshes: int = Field(description="Mesh assets.")
    bbox_min_m: tuple[float, float, float] = Field(description="Lower corner of the box around all non-plane geoms.")
    bbox_max_m: tuple[float, float, float] = Field(description="Upper corner of that box.")


class DeviceOut(BaseModel):
    """An uploaded device."""

    model_config = ConfigDict(from_attributes=True)

    id: UUID
    name: str
    filename: str = Field(description="The uploaded file's name, for display only.")
    size_bytes: int
    summary: DeviceSummary
    created_at: datetime


#: A shipped user's name, as ``sim/users/<name>`` holds it.
_SHIPPED_USER = re.compile(r"shipped:[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


class TrainJobIn(BaseModel):
    """Train a simulated user."""

    model_config = ConfigDict(extra="forbid")

    kind: Literal[JobKind.TRAIN]
    task: dict[str, Any] = Field(
        description=(
            "A run config as `simuser train` reads it from TOML, tables as objects: task, task_params, "
            "action_rate_hz, perception, control, ppo, training, curriculum. Unset keys keep their defaults; "
            "the job stores the resolved config."
        ),
        examples=[{"task_params": {"targets_per_episode": 3}, "training": {"total_steps": 100000}}],
    )


class EvaluateTaskIn(BaseModel):
    """What to evaluate and how (as `simuser evaluate` takes it)."""

    model_config = ConfigDict(extra="forbid")

    user: str = Field(
        description="'shipped:<name>' for a user shipped with simuser, or the id of your succeeded training job.",
        examples=["shipped:pointing"],
    )
    episodes: int = Field(default=100, ge=1, le=1000, description="Deterministic episodes to run.")
    rate_hz: float = Field(
        default=100.0, ge=20, le=500, description="Policy (control) rate during the evaluation, in Hz."
    )
    variant: Literal["random", "iso"] | None = Field(
        default=None, description="Target layout; unset: the one the user was trained with."
    )
    seed: int = Field(default=0, ge=0, le=2**31 - 1, description="Seed of the episodes.")

    @field_validator("user")
    @classmethod
    def _shipped_name_or_job_id(cls, value: str) -> str:
        if _SHIPPED_USER.fullmatch(value):
            return value
        try:
            return str(UUID(value))
        except ValueError:
            raise ValueError("must be 'shipped:<name>' or the id of a training job") from None

    @property
    def training_job_id(self) -> str | None:
        """The training job evaluated, or None for a shipped user."""
        return None if _SHIPPED_USER.fullmatch(self.user) else self.user


class EvaluateJobIn(BaseModel):
    """Evaluate a trained user: trials, trajectories, summary and plots."""

    model_config = ConfigDict(extra="forbid")

    kind: Literal[JobKind.EVALUATE]
    task: EvaluateTaskIn


JobIn = Annotated[TrainJobIn | EvaluateJobIn, Field(discriminator="kind")]


class JobState(StrEnum):
    """A job's status as the API shows it.

    ``cancelling``: cancelled while running, and its worker has not stopped yet. The database stores it as
    ``cancelled`` with no ``finished_at``; the worker sets that when it stops.
    """

    QUEUED = JobStatus.QUEUED.value
    RUNNING = JobStatus.RUNNING.value
    CANCELLING = "cancelling"
    SUCCEEDED = JobStatus.SUCCEEDED.value
    FAILED = JobStatus.FAILED.value
    CANCELLED = JobStatus.CANCELLED.value


class JobOut(BaseModel):
    """A job, as the worker last reported it."""

    model_config = ConfigDict(from_attributes=True)

    id: UUID
    kind: JobKind
    status: JobState
    config: dict[str, Any] = Field(description="The resolved training config, or the evaluation task.")
    device_id: UUID | None
    progress: dict[str, Any] = Field(
        description=(
            "Training: steps_done, total_steps, steps_per_s, eta_s, metrics (the latest metrics.jsonl line), "
            "resumed_from_step; every job: worker and updated_at (its last heartbeat)."
        )
    )
    error: str | None = Field(description="Why the job failed, in one line.")
    attempts: int = Field(description="How often a worker started the job.")
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None = Field(
        description="When the job ended; for a cancelled one, when its worker stopped."
    )

    @model_validator(mode="after")
    def _cancelling_until_the_worker_stops(self) -> Self:
        if self.status == JobState.CANCELLED and self.finished_at is None:
            self.status = JobState.CANCELLING
        return self


class JobPage(BaseModel):
    """One page of jobs, newest first, with the number of all jobs that match."""

    items: list[JobOut]
    total: int
    limit: int
    offset: int
