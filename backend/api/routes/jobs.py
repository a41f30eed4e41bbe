"""``/api/v1/jobs``: submit, list, read and cancel the current user's jobs, and download evaluation results."""

from __future__ import annotations

from typing import Annotated, Any
from uuid import UUID

from fastapi import APIRouter, Body, HTTPException, Path, Query, status
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse

from backend.api.deps import CurrentUser, QueueDep, SessionDep, SettingsDep, TasksDep
from backend.schemas import ErrorOut, EvaluateJobIn, JobIn, JobOut, JobPage, JobState, TrainJobIn
from backend.services import jobs
from backend.services.jobs import (
    JobCheckFailed,
    JobFinished,
    JobInvalid,
    JobNotFound,
    JobRejected,
    QueueUnavailable,
    ResultNotFound,
    ResultsNotReady,
)
from backend.services.quotas import QuotaExceeded
from backend.services.tasks import TasksUnavailable
from core.models import JobKind

MAX_OFFSET = 2**62

router = APIRouter(prefix="/jobs", tags=["jobs"])

_NOT_FOUND: dict[int | str, dict[str, Any]] = {404: {"model": ErrorOut, "description": "No such job in your account."}}
_RESULT_ERRORS: dict[int | str, dict[str, Any]] = {
    404: {"model": ErrorOut, "description": "No such job of yours, or no such result (training jobs have none)."},
    409: {"model": ErrorOut, "description": "The job has not succeeded (yet); the detail says where it is."},
}
_PLOT_NAME = r"^[A-Za-z0-9_-]{1,64}$"


@router.post(
    "",
    status_code=status.HTTP_202_ACCEPTED,
    responses={
        413: {"model": ErrorOut, "description": "The body is over MAX_JSON_BODY_BYTES."},
        422: {
            "description": (
                "The config or task is not usable (the detail says why, in one line), or the body is malformed or "
                "breaks its task's rules (the detail lists the fields, as for any invalid body)."
            )
        },
        429: {"model": ErrorOut, "description": "One of your quotas would be exceeded; the detail names it."},
        503: {
            "model": ErrorOut,
            "description": "The config or the tasks could not be checked, or the queue is unreachable.",
        },
    },
)
def submit_job(
    job: Annotated[JobIn, Body(description="What to run: kind 'train' with a run config, or 'evaluate'.")],
    session: SessionDep,
    queue: QueueDep,
    settings: SettingsDep,
    tasks: TasksDep,
    user: CurrentUser,
) -> JobOut:
    """Queue a training or evaluation job; poll it with `GET /api/v1/jobs/{id}`."""
    try:
        limits = jobs.Limits.from_settings(settings)
        if isinstance(job, TrainJobIn):
            submitted = jobs.submit_train_job(
                session, queue, limits, tasks, owner_id=user.id, task=job.task, device=job.device
            )
        else:
            assert isinstance(job, EvaluateJobIn)
            submitted = jobs.submit_evaluate_job(session, queue, limits, tasks, owner_id=user.id, task=job.task)
    except JobInvalid as error:
        # Where pydantic would have put them, had the task's rules been the body's schema.
        body = ("body", JobKind.EVALUATE.value, "task")
        raise RequestValidationError([{**item, "loc": (*body, *item["loc"])} for item in error.errors]) from error
    except JobRejected as error:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, str(error)) from error
    except QuotaExceeded as error:
        raise HTTPException(status.HTTP_429_TOO_MANY_REQUESTS, str(error)) from error
    except (JobCheckFailed, TasksUnavailable) as error:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, f"{error}; nothing was queued") from error
    except QueueUnavailable as error:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, f"{error}; try again later") from error
    return JobOut.model_validate(submitted)


@router.get("")
def list_jobs(
    session: SessionDep,
    user: CurrentUser,
    job_status: Annotated[JobState | None, Query(alias="status", description="Only jobs with this status.")] = None,
    kind: Annotated[JobKind | None, Query(description="Only jobs of this kind.")] = None,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    # Bounded so the value always fits the databases' 64-bit integers.
    offset: Annotated[int, Query(ge=0, le=MAX_OFFSET)] = 0,
) -> JobPage:
    """The current user's jobs, newest first, a page at a time."""
    items, total = jobs.list_jobs(session, user.id, status=job_status, kind=kind, limit=limit, offset=offset)
    return JobPage(items=[JobOut.model_validate(job) for job in items], total=total, limit=limit, offset=offset)


@router.get("/{job_id}", responses=_NOT_FOUND)
def get_job(job_id: UUID, session: SessionDep, user: CurrentUser) -> JobOut:
    """One of the current user's jobs, with its latest progress."""
    try:
        return JobOut.model_validate(jobs.get_job(session, user.id, str(job_id)))
    except JobNotFound as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error)) from error


@router.post(
    "/{job_id}/cancel",
    responses={**_NOT_FOUND, 409: {"model": ErrorOut, "description": "The job has succeeded or failed already."}},
)
def cancel_job(job_id: UUID, session: SessionDep, user: CurrentUser) -> JobOut:
    """Cancel a queued job (cancelled at once) or a running one (cancelling until its worker stops, within seconds;
    a training keeps its checkpoint)."""
    try:
        return JobOut.model_validate(jobs.cancel_job(session, user.id, str(job_id)))
    except JobNotFound as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error)) from error
    except JobFinished as error:
        raise HTTPException(status.HTTP_409_CONFLICT, str(error)) from error


def _result_response(
    session: SessionDep,
    settings: SettingsDep,
    user: CurrentUser,
    job_id: UUID,
    name: str,
    media_type: str,
    download: bool = True,
) -> FileResponse:
    try:
        path = jobs.result_file(session, settings.artifacts_dir, user.id, str(job_id), name)
    except (JobNotFound, ResultNotFound) as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error)) from error
    except ResultsNotReady as error:
        raise HTTPException(status.HTTP_409_CONFLICT, str(error)) from error
    # Files meant for other programs come as attachments under their own names.
    return FileResponse(path, media_type=media_type, filename=path.name if download else None)


@router.get(
    "/{job_id}/summary",
    responses={**_RESULT_ERRORS, 200: {"content": {"application/json": {}}, "description": "summary.json"}},
    response_class=FileResponse,
)
def get_summary(job_id: UUID, session: SessionDep, settings: SettingsDep, user: CurrentUser) -> FileResponse:
    """An evaluation's summary: success rate, trial and movement times, Fitts fit, throughput, effort."""
    return _result_response(session, settings, user, job_id, "summary", "application/json", download=False)


@router.get(
    "/{job_id}/trials.csv",
    responses={**_RESULT_ERRORS, 200: {"content": {"text/csv": {}}, "description": "One row per trial."}},
    response_class=FileResponse,
)
def get_trials(job_id: UUID, session: SessionDep, settings: SettingsDep, user: CurrentUser) -> FileResponse:
    """An evaluation's trials, one row each (columns as `sim.evaluation` documents them)."""
    return _result_response(session, settings, user, job_id, "trials.csv", "text/csv")


@router.get(
    "/{job_id}/trajectories",
    responses={**_RESULT_ERRORS, 200: {"content": {"application/octet-stream": {}}, "description": "An .npz file."}},
    response_class=FileResponse,
)
def get_trajectories(job_id: UUID, session: SessionDep, settings: SettingsDep, user: CurrentUser) -> FileResponse:
    """An evaluation's per-step trajectories (NumPy .npz: qpos, joint angles, fingertip, activations, ...)."""
    return _result_response(session, settings, user, job_id, "trajectories", "application/octet-stream")


@router.get(
    "/{job_id}/report.html",
    responses={**_RESULT_ERRORS, 200: {"content": {"text/html": {}}, "description": "A self-contained page."}},
    response_class=FileResponse,
)
def get_report_html(job_id: UUID, session: SessionDep, settings: SettingsDep, user: CurrentUser) -> FileResponse:
    """An evaluation's report as one HTML page: figures, plots, device preview, config and versions."""
    return _result_response(session, settings, user, job_id, "report.html", "text/html; charset=utf-8", download=False)


@router.get(
    "/{job_id}/report.pdf",
    responses={**_RESULT_ERRORS, 200: {"content": {"application/pdf": {}}, "description": "The report as PDF."}},
    response_class=FileResponse,
)
def get_report_pdf(job_id: UUID, session: SessionDep, settings: SettingsDep, user: CurrentUser) -> FileResponse:
    """An evaluation's report as a PDF, for printing or sharing."""
    return _result_response(session, settings, user, job_id, "report.pdf", "application/pdf")


@router.get(
    "/{job_id}/plots/{name}.svg",
    responses={**_RESULT_ERRORS, 200: {"content": {"image/svg+xml": {}}, "description": "The plot."}},
    response_class=FileResponse,
)
def get_plot(
    job_id: UUID,
    name: Annotated[str, Path(pattern=_PLOT_NAME, description="A plot the evaluation drew, e.g. fitts.")],
    session: SessionDep,
    settings: SettingsDep,
    user: CurrentUser,
) -> FileResponse:
    """One of an evaluation's plots, as SVG."""
    try:
        path = jobs.plot_file(session, settings.artifacts_dir, user.id, str(job_id), name)
    except (JobNotFound, ResultNotFound) as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error)) from error
    except ResultsNotReady as error:
        raise HTTPException(status.HTTP_409_CONFLICT, str(error)) from error
    return FileResponse(path, media_type="image/svg+xml")
