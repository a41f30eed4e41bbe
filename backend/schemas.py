"""Pydantic models at the REST boundary: what the API takes and returns."""

from __future__ import annotations

import re
from datetime import datetime
from enum import StrEnum
from typing import Annotated, Any, Literal, Self
from uuid import UUID

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from core.models import JobKind, JobStatus


class ErrorOut(BaseModel):
    """Every error response: one readable line."""

    detail: str


HealthState = Literal["ok", "down"]
PlatformState = Literal["ok", "degraded", "down"]


class HealthOut(BaseModel):
    """What of the platform works. The API answered, so it is up; its database and its workers may not be."""

    status: PlatformState = Field(
        description="ok: everything works; degraded: the API serves, but no worker runs the queued jobs; "
        "down: the database does not answer"
    )
    database: HealthState
    worker: HealthState = Field(description="ok when a worker was alive within WORKER_DOWN_AFTER_S")
    workers: int = Field(description="Workers alive within WORKER_DOWN_AFTER_S.")
    detail: str | None = Field(default=None, description="What is down, in one line; null when nothing is.")


class DeviceElement(BaseModel):
    """An interactive element of a device, found by its name (``docs/devices.md``)."""

    model_config = ConfigDict(frozen=True)

    name: str = Field(description="The joint's name (a stick of two hinges: their common stem), or the display geom's.")
    kind: Literal["button", "switch", "knob", "slider", "stick", "display"]
    joints: list[str] = Field(description="Its joints: one, a stick's x and y hinges, or none for a display.")
    range: tuple[float, float] = Field(description="The joint's range: m for slide joints, rad for hinges and balls.")
    stiffness: float = Field(description="The joint's spring: N/m or N·m/rad.")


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
    elements: list[DeviceElement] = Field(
        default_factory=list,
        description="Its interactive elements: buttons, switches, knobs, sliders, sticks and displays.",
    )
    site_radii_m: list[float] = Field(
        default_factory=list,
        description="Each named site's radius (its first size) in the order of sites: a target site's radius. "
        "Empty for a device uploaded before radii were listed.",
    )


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


#: MJCF names the API accepts as target sites (anchored: pydantic searches a pattern rather than matching it whole).
_SITE_NAME = re.compile(r"^[^\x00-\x1f]{1,200}$")

#: Three finite numbers; their bounds are the evaluated task's (`backend.services.tasks`).
Vector3 = tuple[float, float, float]


class DevicePlacementIn(BaseModel):
    """One of your devices, where it sits in front of the simulated user, and which of its sites are targets.

    Position and orientation take the bounds and defaults of the evaluated user's task: its ``device_position_m``
    and ``device_euler_deg`` parameters in ``GET /api/v1/tasks``."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    id: UUID = Field(description="A device from POST /api/v1/devices.")
    position_m: Vector3 | None = Field(
        default=None,
        description=(
            "Where the device's origin sits relative to the user's right shoulder, in metres: forward, left, up. "
            "Unset: the task's default (its device_position_m), the centre of the paper's target plane."
        ),
    )
    euler_deg: Vector3 | None = Field(
        default=None,
        description=(
            "The device's orientation as MJCF euler angles (x, y, z), in degrees. Unset: the task's default "
            "(its device_euler_deg)."
        ),
    )
    target_sites: list[Annotated[str, Field(pattern=_SITE_NAME.pattern)]] | None = Field(
        default=None,
        min_length=1,
        max_length=100,
        description=(
            "Names of the device's sites that are pointing targets (a target's radius is its site's size). "
            "Unset: every site whose name starts with 'target'."
        ),
        examples=[["target_play", "target_stop"]],
    )


class TrainJobIn(BaseModel):
    """Train a simulated user."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    kind: Literal[JobKind.TRAIN]
    task: dict[str, Any] = Field(
        description=(
            "A run config as `simuser train` reads it from TOML, tables as objects: task, task_params, "
            "action_rate_hz, perception, control, ppo, training, curriculum. Unset keys keep their defaults; "
            "the job stores the resolved config."
        ),
        examples=[{"task_params": {"targets_per_episode": 3}, "training": {"total_steps": 100000}}],
    )
    device: DevicePlacementIn | None = Field(
        default=None,
        description=(
            "One of your devices to train on, for a task that takes devices (GET /api/v1/tasks): the device task "
            "operates its elements, pointing points at its target sites. Evaluations of the trained user use it, "
            "placed so, unless they name another."
        ),
    )


class EvaluateTaskIn(BaseModel):
    """What to evaluate and how (as `simuser evaluate` takes it)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    user: str = Field(
        description="'shipped:<name>' for a user shipped with simuser, or the id of your succeeded training job.",
        examples=["shipped:pointing"],
    )
    episodes: int = Field(default=100, ge=1, le=1000, description="Deterministic episodes to run.")
    rate_hz: float | None = Field(
        default=None,
        ge=20,
        le=500,
        description=(
            "Policy (control) rate during the evaluation, in Hz. Unset: the rate the user was trained at, the one "
            "its policy acts as trained at."
        ),
    )
    variant: Annotated[str, Field(max_length=64)] | None = Field(
        default=None,
        description=(
            "Target layout, one of the user's task's variants (GET /api/v1/tasks), e.g. pointing's 'random' on the "
            "paper's plane, 'iso' (ISO 9241-9 circle) or 'device' (the device's target sites). Unset: 'device' "
            "with a device, else the one the user was trained with."
        ),
    )
    device: DevicePlacementIn | None = Field(
        default=None,
        description=(
            "A device to evaluate on, for a task that takes devices; its target sites are the targets unless "
            "variant says else."
        ),
    )
    task_params: dict[str, Any] = Field(
        default_factory=dict,
        description=(
            "Task parameters that differ from the trained user's; unset keep theirs. Each must be one of the user's "
            "task's job_parameters (GET /api/v1/tasks: a JSON Schema with their types, ranges and defaults)."
        ),
        examples=[{"dwell_time_s": 0.3, "targets_per_episode": 10}],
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

    @model_validator(mode="after")
    def _device_variant_needs_a_device(self) -> Self:
        if self.variant == "device" and self.device is None:
            raise ValueError("variant 'device' takes its targets from a device: give device.id")
        return self

    @property
    def training_job_id(self) -> str | None:
        """The training job evaluated, or None for a shipped user."""
        return None if _SHIPPED_USER.fullmatch(self.user) else self.user


class EvaluateJobIn(BaseModel):
    """Evaluate a trained user: trials, trajectories, summary and plots."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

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
    parent_id: UUID | None = Field(default=None, description="The study this evaluation is a condition of.")
    condition: str | None = Field(default=None, description="Its condition's name in that study.")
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


_CONDITION_NAME = r"^[A-Za-z0-9][A-Za-z0-9 _.,=+-]{0,99}$"
#: A grid axis: a task parameter, or one component of the device's position or orientation.
_GRID_AXIS = r"^(task_params\.[a-z][a-z0-9_]{0,63}|device\.position_m\.(forward|left|up)|device\.euler_deg\.[xyz])$"


class StudyConditionIn(BaseModel):
    """One condition: a name and what it changes of the study's evaluation (the rest is the study's)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    name: str = Field(pattern=_CONDITION_NAME, description="Shown in tables and plots; unique in the study.")
    user: str | None = Field(default=None, description="Another user than the study's (same form).")
    episodes: int | None = Field(default=None, ge=1, le=1000)
    rate_hz: float | None = Field(default=None, ge=20, le=500)
    variant: Annotated[str, Field(max_length=64)] | None = None
    task_params: dict[str, Any] | None = Field(default=None, description="Merged over the study's task_params.")
    device: dict[str, Any] | None = Field(
        default=None, description="Merged over the study's device: another id, position_m, euler_deg, target_sites."
    )


class StudyIn(BaseModel):
    """A design study: the evaluation every condition starts from, then listed conditions and/or a grid."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    name: str = Field(default="study", pattern=_CONDITION_NAME)
    user: str = Field(description="As for an evaluation: 'shipped:<name>' or your training job's id.")
    episodes: int = Field(default=20, ge=1, le=1000, description="Episodes of each condition.")
    seed: int = Field(default=0, ge=0, le=2**31 - 1, description="Seed of every condition's episodes: a paired design.")
    rate_hz: float | None = Field(default=None, ge=20, le=500)
    variant: Annotated[str, Field(max_length=64)] | None = None
    task_params: dict[str, Any] = Field(default_factory=dict)
    device: dict[str, Any] | None = Field(
        default=None, description="A device placement as in an evaluation (id, position_m, euler_deg, target_sites)."
    )
    conditions: list[StudyConditionIn] | None = Field(default=None, min_length=1, max_length=64)
    grid: dict[Annotated[str, Field(pattern=_GRID_AXIS)], list[float]] | None = Field(
        default=None,
        max_length=4,
        description="A sweep: every combination of these values becomes a condition (with each listed one).",
        examples=[{"device.position_m.forward": [0.4, 0.5, 0.6], "device.euler_deg.y": [0, 45]}],
    )
    baseline: str | None = Field(default=None, description="Compare every condition with this one (else all pairs).")


class StudyConditionOut(BaseModel):
    """A condition and its evaluation job, as the worker last reported it."""

    name: str
    parameters: dict[str, float] = Field(description="Its grid values, for the heatmaps.")
    job: JobOut


class StudyOut(BaseModel):
    """A study: its state, its conditions and, once compared, where its results are."""

    id: UUID
    name: str
    status: Literal["queued", "running", "comparing", "succeeded", "failed", "cancelling", "cancelled"]
    error: str | None
    created_at: datetime
    finished_at: datetime | None
    baseline: str | None
    conditions: list[StudyConditionOut]
    progress: dict[str, Any] = Field(description="Conditions queued, running, succeeded, failed, cancelled.")
    results: list[str] = Field(description="The result files once compared (GET .../results/<name>).")


class JobPage(BaseModel):
    """One page of jobs, newest first, with the number of all jobs that match."""

    items: list[JobOut]
    total: int
    limit: int
    offset: int


class MeOut(BaseModel):
    """The user whose token came with the request."""

    model_config = ConfigDict(from_attributes=True)

    name: str


class TaskOut(BaseModel):
    """A task the platform runs, as its config in ``sim`` declares it."""

    name: str = Field(description="What a run config's task names.")
    title: str = Field(description="The task's name for people.")
    env_id: str = Field(description="Its Gymnasium id.")
    description: str
    parameters: dict[str, Any] = Field(
        description="JSON Schema of the task's config (a training's task_params): types, defaults, ranges, docs."
    )
    job_parameters: dict[str, Any] = Field(
        description="JSON Schema of the parameters an evaluation's task_params may set; no properties: none."
    )
    variants: list[str] = Field(description="What an evaluation's variant may name; empty: the task has none.")
    takes_devices: bool = Field(description="Whether an evaluation may place a device (task.device).")


class TaskListOut(BaseModel):
    """Every task the platform runs, by name."""

    tasks: list[TaskOut]


class TrainedUserOut(BaseModel):
    """A trained user that an evaluation can use."""

    model_config = ConfigDict(from_attributes=True)

    id: str = Field(description="What an evaluation's task.user takes: 'shipped:<name>' or a training job's id.")
    name: str = Field(description="For display: the shipped user's name, or 'training' and the job id's start.")
    source: Literal["shipped", "training"]
    config: dict[str, Any] = Field(description="The run config the user was trained with.")
    created_at: datetime | None = Field(description="When the training job was submitted; null for a shipped user.")
    perception: Literal["vision", "privileged"] = Field(
        description="'vision': the user finds its target through the eye camera alone (its device's look matters); "
        "'privileged': it reads the target's coordinates."
    )
