"""Jobs: submitted (checked, committed, then enqueued), listed, cancelled, and their results found.

A training config is checked by ``python -m sim.check_config`` in a child process, which runs `sim.config`
(the one definition of a config) without bringing MuJoCo into the server; the job stores the resolved
config it prints. The worker checks it again when it runs the job. An evaluation is checked against the
description of the evaluated user's task (`backend.services.tasks`).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from uuid import UUID

import numpy as np
from scipy.spatial.transform import Rotation
from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from backend.schemas import DevicePlacementIn, EvaluateTaskIn, JobState, TaskOut
from backend.services import quotas, trained_users
from backend.services.children import ChildTimedOut, python_module, run_child
from backend.services.devices import CHECKER_ERROR_PREFIX
from backend.services.quotas import Quotas
from backend.services.tasks import (
    FieldError,
    TaskCatalog,
    evaluation_errors,
    resolved_placement,
    resolved_task_params,
    takes,
)
from core.job_config import request_problems
from core.job_files import REPORT_HTML, REPORT_PDF, SUMMARY, TRAJECTORIES, TRIALS, JobFiles
from core.models import Device, Job, JobKind, JobStatus, utc_now
from core.queue import JobQueue
from core.settings import Settings

logger = logging.getLogger(__name__)

#: The result files of an evaluation job, by the name the API serves them under.
RESULT_FILES = {
    "summary": SUMMARY,
    "trials.csv": TRIALS,
    "trajectories": TRAJECTORIES,
    "report.html": REPORT_HTML,
    "report.pdf": REPORT_PDF,
}
#: Sites named so are pointing targets (`sim.tasks.pointing.TARGET_SITE_PREFIX`; the server does not import sim).
TARGET_SITE_PREFIX = "target"
_FINISHED = (JobStatus.SUCCEEDED, JobStatus.FAILED, JobStatus.CANCELLED)
#: The farthest the fingertip gets from the shoulder: 0.79 m over 3000 random joint angles within their ranges
#: (measured with `sim.body`'s arm, which the server does not import). A device wholly beyond it cannot be touched.
ARM_REACH_M = 0.8


@dataclass(frozen=True)
class Limits:
    """What bounds a submission: the owner's quotas, where their files are counted, the config check's time."""

    quotas: Quotas
    artifacts_dir: Path
    check_timeout_s: float

    @classmethod
    def from_settings(cls, settings: Settings) -> Limits:
        return cls(Quotas.from_settings(settings), settings.artifacts_dir, settings.job_config_check_timeout_s)


class JobNotFound(LookupError):
    """No job with that id belongs to the user."""


class JobRejected(ValueError):
    """The job cannot run as asked (a bad config, an unusable user); the message says why in one line."""


class JobInvalid(JobRejected):
    """Fields of the request break the rules of its task; ``errors`` says where and how, as pydantic would."""

    def __init__(self, errors: list[FieldError]) -> None:
        super().__init__("; ".join(f"{'.'.join(map(str, error['loc']))}: {error['msg']}" for error in errors))
        self.errors = errors


class JobCheckFailed(RuntimeError):
    """The config checker itself failed, so the config was not judged."""


class QueueUnavailable(RuntimeError):
    """The job was stored but the queue did not take it; it is marked failed."""


class JobFinished(ValueError):
    """The job has ended already, so it cannot be cancelled."""


class ResultsNotReady(ValueError):
    """The job has not succeeded, so it has no results yet (or will have none)."""


class ResultNotFound(LookupError):
    """The job has no such result file."""


def run_checker(
    module: str, request: object, *, timeout_s: float, check: str, checker: str, answer: str = "answer"
) -> dict[str, Any]:
    """What the sim module ``module`` prints as JSON for ``request`` on its stdin, run in a child process.

    Raises `JobRejected` with the module's one-line reason for a bad request, `JobCheckFailed` when it gives no
    verdict within ``timeout_s`` or fails; ``check``, ``checker`` and ``answer`` name the step and what it
    prints in those messages ("the config check", "the config checker", "config").
    """
    try:
        child = run_child(python_module(module), stdin=json.dumps(request).encode(), timeout_s=timeout_s)
    except ChildTimedOut:
        raise JobCheckFailed(f"{check} did not finish within {timeout_s:g} s") from None
    errors = child.stderr_lines()
    # Every simuser checker reports a rejection the same way.
    if child.returncode == 1 and errors and errors[-1].startswith(CHECKER_ERROR_PREFIX):
        raise JobRejected(errors[-1].removeprefix(CHECKER_ERROR_PREFIX))
    if child.returncode != 0:
        logger.error("%s exited with %s: %s", module, child.returncode, "\n".join(errors[-20:]))
        raise JobCheckFailed(f"{checker} failed (exit status {child.returncode})")
    try:
        printed = json.loads(child.stdout)
    except json.JSONDecodeError:
        printed = None
    if not isinstance(printed, dict):
        raise JobCheckFailed(f"{checker} printed an unexpected {answer}")
    return printed


def check_train_config(
    task: dict[str, Any], *, timeout_s: float, teacher: tuple[str, dict[str, Any]] | None = None
) -> dict[str, Any]:
    """The resolved config of ``task``, as ``python -m sim.check_config`` prints it (see `run_checker`); with
    ``teacher`` (a distillation's teacher, its name and config) checked against it too."""
    return run_checker(
        "sim.check_config",
        task if teacher is None else {"config": task, "teacher": {"name": teacher[0], "config": teacher[1]}},
        timeout_s=timeout_s,
        check="the config check",
        checker="the config checker",
        answer="config",
    )


def check_start(
    session: Session, owner_id: int, init_from: object, field: str = "training.init_from"
) -> dict[str, Any] | None:
    """A training's ``training.init_from`` (or a distillation's teacher, ``field``) must name a shipped user
    (``shipped:<name>``) or one of the owner's succeeded training jobs (its id), never a folder; the worker
    finds the folder. The config that user was trained with, if one is named."""
    if init_from in (None, ""):
        return None
    if isinstance(init_from, str) and init_from.startswith(trained_users.SHIPPED_PREFIX):
        return _shipped_user_config(init_from, field=field)
    try:
        job_id = str(UUID(str(init_from)))
    except ValueError:
        raise JobRejected(
            f"{field}: name a shipped user as 'shipped:<name>' or one of your succeeded training jobs by "
            "its id, never a folder"
        ) from None
    return dict(_succeeded_training(session, owner_id, job_id).config)


def submit_train_job(
    session: Session,
    queue: JobQueue,
    limits: Limits,
    catalog: TaskCatalog | None = None,
    *,
    owner_id: int,
    task: dict[str, Any],
    device: DevicePlacementIn | None = None,
) -> Job:
    """Check a training config and the owner's quotas, store the job with the resolved config, commit, then
    enqueue it. With ``device`` (one of the owner's, for a task that takes devices, described by ``catalog``) the
    training runs on it: its placement becomes the config's device parameters, and the worker gives the run its
    copy of the upload."""
    problems = request_problems(task)
    if problems:
        raise JobRejected("; ".join(problems[:3]))
    training = task.get("training")
    check_start(session, owner_id, training.get("init_from") if isinstance(training, dict) else None)
    distillation = task.get("distillation")
    teacher = None
    if isinstance(distillation, dict):
        if not distillation.get("teacher"):
            raise JobRejected(
                "distillation.teacher: name the user to learn from, a shipped user as 'shipped:<name>' or one of "
                "your succeeded training jobs by its id"
            )
        teacher_config = check_start(session, owner_id, distillation["teacher"], field="distillation.teacher")
        assert teacher_config is not None, "a named teacher has the config it was trained with"
        teacher = (str(distillation["teacher"]), teacher_config)
    device_id = None
    if device is not None:
        assert catalog is not None, "a training on a device needs the task catalog"
        device_id = str(device.id)
        task = _on_device(session, catalog, owner_id, task, device)
    config = check_train_config(task, timeout_s=limits.check_timeout_s, teacher=teacher)
    if device_id is not None:
        # Only a check's stand-in: the worker names the run's own copy of the upload.
        config["task_params"].pop("device_path", None)
    steps = int(config.get("training", {}).get("total_steps", 0))
    if steps < 1:
        # The command line may train 0 steps to copy a user; a job that trains nothing is a mistake.
        raise JobRejected(f"training.total_steps must be at least 1 for a training job, not {steps}")
    quotas.check_job(session, limits.artifacts_dir, owner_id, limits.quotas, kind=JobKind.TRAIN, training_steps=steps)
    return _submit(session, queue, Job(owner_id=owner_id, kind=JobKind.TRAIN.value, config=config, device_id=device_id))


#: The file name the config check is given for a training's device; the worker replaces it with the run's copy.
DEVICE_STAND_IN = "device.xml"


def _on_device(
    session: Session, catalog: TaskCatalog, owner_id: int, task: dict[str, Any], device: DevicePlacementIn
) -> dict[str, Any]:
    """``task`` with the device's placement in its task parameters, checked: the owner's device, a task that takes
    devices, elements (or target sites) it can use, within reach."""
    name = str(task.get("task", "pointing"))
    described = catalog.task(name)
    if described is None:
        raise JobRejected(f"task {name!r} is not one this server runs")
    if not described.takes_devices:
        takers = [other.name for other in catalog.describe().tasks if other.takes_devices]
        raise JobRejected(f"the {name} task takes no device; train {' or '.join(takers)} users on one")
    stored = owned_device(session, owner_id, str(device.id))
    placement = resolved_placement(described, device.model_dump(mode="json"))
    params = dict(task.get("task_params") or {})
    if takes(described, "variant"):
        params.setdefault("variant", "device")
        sites = list(stored.summary.get("sites", []))
        wanted = device.target_sites or [site for site in sites if site.startswith(TARGET_SITE_PREFIX)]
        if params["variant"] == "device" and (not wanted or any(site not in sites for site in wanted)):
            raise JobRejected(
                f"device {device.id} has no target sites to train on (sites named {TARGET_SITE_PREFIX}*, or those "
                f"device.target_sites names; its sites: {', '.join(sites) or 'none'})"
            )
        if device.target_sites:
            params["target_sites"] = list(device.target_sites)
    else:
        check_has_elements(stored)
    _check_reach(session, str(device.id), placement)
    params |= {"device_path": DEVICE_STAND_IN, "device_position_m": placement["position_m"],
               "device_euler_deg": placement["euler_deg"]}  # fmt: skip
    return {**task, "task_params": params}


def _succeeded_training(session: Session, owner_id: int, job_id: str) -> Job:
    """The owner's succeeded training job ``job_id``; another user's job reads as missing."""
    source = session.get(Job, job_id)
    if source is None or source.owner_id != owner_id or source.kind != JobKind.TRAIN:
        raise JobRejected(f"no training job {job_id} in your account")
    if source.status != JobStatus.SUCCEEDED:
        raise JobRejected(f"training job {job_id} is {source.status}; use it once it has succeeded")
    return source


def submit_evaluate_job(
    session: Session, queue: JobQueue, limits: Limits, catalog: TaskCatalog, *, owner_id: int, task: EvaluateTaskIn
) -> Job:
    """Store an evaluation of a shipped user or of one of the owner's succeeded training jobs within the owner's
    quotas, then enqueue it; its variant, device placement and task parameters are checked against the user's
    task as ``catalog`` describes it (`TasksUnavailable` when it cannot)."""
    job = prepare_evaluate_job(session, catalog, owner_id=owner_id, task=task)
    quotas.check_job(
        session, limits.artifacts_dir, owner_id, limits.quotas, kind=JobKind.EVALUATE, episodes=task.episodes
    )
    return _submit(session, queue, job)


def prepare_evaluate_job(session: Session, catalog: TaskCatalog, *, owner_id: int, task: EvaluateTaskIn) -> Job:
    """The evaluation job ``task`` asks for, checked (see `submit_evaluate_job`) but neither stored nor sent."""
    source_id = task.training_job_id
    if source_id is not None:
        trained = dict(_succeeded_training(session, owner_id, source_id).config)
    else:
        trained = _shipped_user_config(task.user, field="task.user")
    user_task = str(trained.get("task", "pointing"))
    problems = request_problems(task.task_params, "task.task_params")
    if problems:
        raise JobRejected("; ".join(problems[:3]))
    described = catalog.task(user_task)
    if described is None:
        raise JobRejected(f"{task.user} is a {user_task} user, a task this server does not run")
    _check_applicable(task, described, catalog.describe().tasks)
    trained_params = trained.get("task_params")
    errors = evaluation_errors(task, described, trained_params if isinstance(trained_params, dict) else {})
    if errors:
        raise JobInvalid(errors)
    config = task.model_dump(mode="json")
    # Only the parameters the request changes: the rest are the trained user's.
    config["task_params"] = resolved_task_params(described, task.task_params)
    device_id = None
    trained_on = _trained_device(session, source_id) if source_id is not None and task.device is None else None
    if trained_on is not None:
        # A user trained on a device is evaluated on it, placed as it was trained, unless the request says else.
        device_id, config["device"] = trained_on
    elif task.device is not None:
        device_id = str(task.device.id)
        _check_device(session, owner_id, device_id, task, described)
        config["device"] = resolved_placement(described, config["device"])
        _check_reach(session, device_id, config["device"])
    if config.get("device") is not None:
        if not takes(described, "variant"):
            config["device"].pop("target_sites", None)  # a task without target variants operates the device
        elif config.get("variant") is None:
            config["variant"] = "device"
    return Job(owner_id=owner_id, kind=JobKind.EVALUATE.value, config=config, device_id=device_id)


def _trained_device(session: Session, training_job_id: str) -> tuple[str, dict[str, Any]] | None:
    """The device a training job trained on, and its placement there, if it trained on one."""
    source = session.get(Job, training_job_id)
    if source is None or source.device_id is None:
        return None
    if session.get(Device, source.device_id) is None:
        raise JobRejected(
            f"the device training job {training_job_id} trained on was deleted; name a device in task.device"
        )
    params = source.config.get("task_params") or {}
    placement = {
        "id": source.device_id,
        "position_m": params.get("device_position_m"),
        "euler_deg": params.get("device_euler_deg"),
        "target_sites": params.get("target_sites") or None,
    }
    return str(source.device_id), placement


def _check_applicable(task: EvaluateTaskIn, described: TaskOut, tasks: Sequence[TaskOut]) -> None:
    """A variant, device or task parameters only for a user whose task has them; `JobRejected` naming the tasks
    that do."""
    given = [name for name in ("variant", "device") if getattr(task, name) is not None]
    given += ["task_params"] if task.task_params else []
    refused = [name for name in given if not takes(described, name)]
    if not refused:
        return
    takers = [other.name for other in tasks if all(takes(other, name) for name in refused)]
    users = f"{' and '.join(takers)} users only" if takers else "no task's users"
    raise JobRejected(
        f"{task.user} is a {described.name} user; {', '.join(refused)} apply to {users}: "
        "leave them out to evaluate it on its own task"
    )


def _shipped_user_config(user: str, *, field: str) -> dict[str, Any]:
    """The run config the shipped user ``shipped:<name>`` was trained with; `JobRejected` listing them if none is
    shipped so."""
    name = user.removeprefix(trained_users.SHIPPED_PREFIX)
    folder = trained_users.shipped_users_dir()
    shipped = trained_users.shipped_user(folder, name) if trained_users.SHIPPED_NAME.fullmatch(name) else None
    if shipped is None:
        listed = ", ".join(user.id for user in trained_users.shipped_users(folder)) or "none are installed"
        raise JobRejected(f"{field}: no shipped user {name!r}; shipped users: {listed}")
    return shipped.config


def owned_device(session: Session, owner_id: int, device_id: str) -> Device:
    """The owner's device ``device_id``; another user's reads as missing."""
    device = session.get(Device, device_id)
    if device is None or device.owner_id != owner_id:
        raise JobRejected(f"no device {device_id} in your account; upload it with POST /api/v1/devices")
    return device


def _check_device(session: Session, owner_id: int, device_id: str, task: EvaluateTaskIn, described: TaskOut) -> None:
    """The device must be the owner's, and have what the evaluation uses: the target sites it points at, or, for a
    task without target variants (operating a device), interactive elements."""
    device = owned_device(session, owner_id, device_id)
    if not takes(described, "variant"):
        check_has_elements(device)
        return
    if task.variant not in (None, "device"):
        return
    assert task.device is not None
    sites = list(device.summary.get("sites", []))
    listed = ", ".join(sites) if sites else "none"
    if task.device.target_sites is not None:
        missing = [name for name in task.device.target_sites if name not in sites]
        if missing:
            raise JobRejected(f"device {device_id} has no site {', '.join(map(repr, missing))}; its sites: {listed}")
    elif not any(name.startswith(TARGET_SITE_PREFIX) for name in sites):
        raise JobRejected(
            f"device {device_id} has no site named {TARGET_SITE_PREFIX}*; name its target sites so, or list them in "
            f"device.target_sites (its sites: {listed})"
        )


def check_has_elements(device: Device) -> None:
    """`JobRejected` for a device without interactive elements (an upload from before they were found, or scenery)."""
    if not device.summary.get("elements"):
        raise JobRejected(
            f"device {device.id} has no interactive elements (joints named button*, switch*, knob*, slider*, stick*; "
            "see docs/devices.md); add them and upload it again"
        )


def nearest_point_m(device: Device, placement: dict[str, Any]) -> float:
    """How far from the shoulder the nearest point of the device's box is, placed as ``placement`` says."""
    rotation = Rotation.from_euler("XYZ", placement["euler_deg"], degrees=True)  # MJCF's euler: rotating x, y, z
    position = np.asarray(placement["position_m"], dtype=float)
    low, high = (np.asarray(device.summary[key], dtype=float) for key in ("bbox_min_m", "bbox_max_m"))
    shoulder = rotation.inv().apply(-position)  # the shoulder in the device's frame
    return float(np.linalg.norm(shoulder - np.clip(shoulder, low, high)))


def _check_reach(session: Session, device_id: str, placement: dict[str, Any]) -> None:
    """The device must come within the arm's reach somewhere: `JobRejected` saying how far off it is."""
    device = session.get(Device, device_id)
    assert device is not None
    distance = nearest_point_m(device, placement)
    if distance > ARM_REACH_M:
        raise JobRejected(
            f"device {device_id} placed at position_m {list(placement['position_m'])} is out of reach: its nearest "
            f"point is {distance:.2f} m from the shoulder, the arm reaches {ARM_REACH_M:g} m; move it closer"
        )


def _submit(session: Session, queue: JobQueue, job: Job) -> Job:
    session.add(job)
    session.commit()
    try:
        queue.enqueue(job.id)
    except Exception as error:
        logger.exception("could not enqueue job %s", job.id)
        job.status, job.finished_at = JobStatus.FAILED.value, utc_now()
        job.error = "the job queue did not take the job; submit it again"
        session.commit()
        raise QueueUnavailable(f"the job queue is unreachable ({type(error).__name__})") from error
    return job


def list_jobs(
    session: Session,
    owner_id: int,
    *,
    status: JobState | None = None,
    kind: JobKind | None = None,
    limit: int,
    offset: int,
) -> tuple[Sequence[Job], int]:
    """One page of the owner's jobs, newest first, and how many match in all."""
    matching = select(Job).where(Job.owner_id == owner_id)
    if status is JobState.CANCELLING:
        matching = matching.where((Job.status == JobStatus.CANCELLED.value) & Job.finished_at.is_(None))
    elif status is JobState.CANCELLED:
        matching = matching.where((Job.status == JobStatus.CANCELLED.value) & Job.finished_at.is_not(None))
    elif status is not None:
        matching = matching.where(Job.status == status.value)
    if kind is not None:
        matching = matching.where(Job.kind == kind.value)
    total = session.scalar(select(func.count()).select_from(matching.subquery())) or 0
    page = matching.order_by(Job.created_at.desc(), Job.id.desc()).limit(limit).offset(offset)
    return session.scalars(page).all(), total


def get_job(session: Session, owner_id: int, job_id: str) -> Job:
    """The job ``job_id`` if ``owner_id`` owns it; another user's job is reported as missing."""
    job = session.get(Job, job_id)
    if job is None or job.owner_id != owner_id:
        raise JobNotFound(f"no job {job_id} in your account")
    return job


def cancel_job(session: Session, owner_id: int, job_id: str) -> Job:
    """Cancel a queued job (it is finished at once) or a running one (it is cancelling until its worker stops).

    The worker finds the cancel on its next heartbeat, stops (a training writes a checkpoint), and sets
    ``finished_at`` with its final progress.
    """
    job = get_job(session, owner_id, job_id)
    while job.status not in _FINISHED:
        # Conditional on the status just read, so that a job the worker finished meanwhile stays finished.
        finished_at = utc_now() if job.status == JobStatus.QUEUED else None
        session.execute(
            update(Job)
            .where((Job.id == job.id) & (Job.status == job.status))
            .values(status=JobStatus.CANCELLED.value, finished_at=finished_at)
            .execution_options(synchronize_session=False)
        )
        session.commit()
        session.refresh(job)
    if job.status != JobStatus.CANCELLED:
        raise JobFinished(f"job {job_id} has {job.status} already; only queued or running jobs can be cancelled")
    return job


def _results(session: Session, artifacts_dir: Path, owner_id: int, job_id: str) -> JobFiles:
    job = get_job(session, owner_id, job_id)
    if job.kind == JobKind.STUDY:
        raise ResultNotFound(f"job {job_id} is a study; its results are at /api/v1/studies/{job_id}/results/<name>")
    if job.kind != JobKind.EVALUATE:
        raise ResultNotFound(
            f"job {job_id} is a training job; evaluate it with a job of kind 'evaluate' and task.user = its id"
        )
    if job.status != JobStatus.SUCCEEDED:
        reason = f" ({job.error})" if job.status == JobStatus.FAILED and job.error else ""
        raise ResultsNotReady(f"job {job_id} is {job.status}{reason}; its results exist once it has succeeded")
    return JobFiles.of(artifacts_dir, job.id)


def result_file(session: Session, artifacts_dir: Path, owner_id: int, job_id: str, name: str) -> Path:
    """The result file ``name`` (a key of `RESULT_FILES`) of the owner's succeeded evaluation job."""
    path = _results(session, artifacts_dir, owner_id, job_id).result(RESULT_FILES[name])
    if not path.is_file():
        raise ResultNotFound(f"job {job_id} has no {name}")
    return path


def plot_file(session: Session, artifacts_dir: Path, owner_id: int, job_id: str, name: str) -> Path:
    """The SVG plot ``name`` of the owner's succeeded evaluation job, if the evaluation drew it."""
    files = _results(session, artifacts_dir, owner_id, job_id)
    available = files.plot_names()
    if name not in available:
        listed = ", ".join(available) if available else "none (too few trials to fit)"
        raise ResultNotFound(f"job {job_id} has no plot {name!r}; its plots: {listed}")
    return files.plot(name)
