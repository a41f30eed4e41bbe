"""``/api/v1/studies``: plan and submit design studies, follow their conditions, cancel them, get their results."""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Annotated, Any
from uuid import UUID

from fastapi import APIRouter, Body, HTTPException, Path, Query, status
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse

from backend.api.deps import CurrentUser, QueueDep, SessionDep, SettingsDep, TasksDep
from backend.schemas import ErrorOut, JobOut, StudyConditionOut, StudyIn, StudyOut
from backend.services import jobs, studies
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
from core.models import Job

router = APIRouter(prefix="/studies", tags=["studies"])

_NOT_FOUND: dict[int | str, dict[str, Any]] = {
    404: {"model": ErrorOut, "description": "No such study in your account."}
}
_MEDIA_TYPES = {
    "analysis": ("application/json", False),
    "report.html": ("text/html; charset=utf-8", False),
    "report.pdf": ("application/pdf", True),
    "trials.csv": ("text/csv", True),
    "trials.parquet": ("application/vnd.apache.parquet", True),
}
_PLOT_NAME = r"[A-Za-z0-9_-]{1,100}"
_PILOT_REFUSED = "The pilot is not a succeeded evaluation of yours, or has too few episodes; the detail says which."
_RESULT_NAMES = "analysis, report.html, report.pdf, trials.csv, trials.parquet or plots/<name> (an SVG)"


def _out(study: Job, conditions: Sequence[Job], plots: list[str]) -> StudyOut:
    planned = {entry["job_id"]: entry for entry in study.config.get("conditions", [])}
    counts: dict[str, int] = {}
    items = []
    for job in conditions:
        shown = JobOut.model_validate(job)
        counts[shown.status.value] = counts.get(shown.status.value, 0) + 1
        entry = planned.get(job.id, {})
        items.append(StudyConditionOut(name=job.condition or job.id, parameters=entry.get("parameters", {}), job=shown))
    state = studies.study_state(study, conditions)
    results = [*studies.RESULT_FILES, *(f"plots/{name}" for name in plots)] if state == "succeeded" else []
    return StudyOut(
        id=UUID(study.id),
        name=str(study.config.get("name", "study")),
        status=state,  # type: ignore[arg-type]
        error=study.error,
        created_at=study.created_at,
        finished_at=study.finished_at,
        baseline=study.config.get("baseline"),
        conditions=items,
        progress={"conditions": len(conditions), **counts, **study.progress},
        results=results,
    )


@router.post(
    "",
    status_code=status.HTTP_202_ACCEPTED,
    responses={
        413: {"model": ErrorOut, "description": "The body is over MAX_JSON_BODY_BYTES."},
        422: {
            "description": (
                "The study cannot be planned, or one of its conditions is not a usable evaluation: the detail names "
                "the condition (conditions[i] and its name) and what is wrong."
            )
        },
        429: {"model": ErrorOut, "description": "One of your quotas would be exceeded; the detail names it."},
        503: {"model": ErrorOut, "description": "The study could not be checked, or the queue is unreachable."},
    },
)
def submit_study(
    study: Annotated[StudyIn, Body(description="The evaluation every condition starts from, conditions, a grid.")],
    session: SessionDep,
    queue: QueueDep,
    settings: SettingsDep,
    tasks: TasksDep,
    user: CurrentUser,
) -> StudyOut:
    """Plan a study and queue its conditions, each an evaluation job that any worker may take; the study compares
    them once they have all ended. Poll it with `GET /api/v1/studies/{id}`."""
    try:
        limits = jobs.Limits.from_settings(settings)
        submitted = studies.submit_study(session, queue, limits, tasks, owner_id=user.id, study=study)
    except JobInvalid as error:
        raise RequestValidationError(error.errors) from error
    except JobRejected as error:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, str(error)) from error
    except QuotaExceeded as error:
        raise HTTPException(status.HTTP_429_TOO_MANY_REQUESTS, str(error)) from error
    except (JobCheckFailed, TasksUnavailable) as error:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, f"{error}; nothing was queued") from error
    except QueueUnavailable as error:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, f"{error}; try again later") from error
    found, conditions = studies.get_study(session, user.id, submitted.id)
    return _out(found, conditions, [])


@router.get("")
def list_studies(
    session: SessionDep,
    user: CurrentUser,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    offset: Annotated[int, Query(ge=0, le=2**62)] = 0,
) -> list[StudyOut]:
    """The current user's studies, newest first."""
    listed = []
    for study in studies.list_studies(session, user.id, limit=limit, offset=offset):
        found, conditions = studies.get_study(session, user.id, study.id)
        listed.append(_out(found, conditions, []))
    return listed


@router.get(
    "/power",
    responses={
        422: {"model": ErrorOut, "description": _PILOT_REFUSED},
        503: {"model": ErrorOut, "description": "The estimate could not be computed."},
    },
)
def power_estimate(
    session: SessionDep,
    settings: SettingsDep,
    user: CurrentUser,
    pilot: Annotated[UUID, Query(description="A succeeded evaluation job of yours: the pilot whose variance is used.")],
    difference_ms: Annotated[float, Query(gt=0, le=60_000, description="The difference in mean trial time to detect.")],
    power: Annotated[float, Query(gt=0, lt=1)] = 0.8,
    alpha: Annotated[float, Query(gt=0, lt=1)] = 0.05,
) -> dict[str, Any]:
    """How many episodes per condition a study needs to detect ``difference_ms`` in mean trial time, from the
    pilot's between-episode variance (a paired t-test over episodes; statsmodels' TTestPower)."""
    try:
        return studies.power_estimate(session, settings.artifacts_dir, user.id, str(pilot),
                                      difference_s=difference_ms / 1000, alpha=alpha, power=power,
                                      timeout_s=settings.job_config_check_timeout_s)  # fmt: skip
    except JobRejected as error:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, str(error)) from error
    except JobCheckFailed as error:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, str(error)) from error


@router.get("/{study_id}", responses=_NOT_FOUND)
def get_study(study_id: UUID, session: SessionDep, settings: SettingsDep, user: CurrentUser) -> StudyOut:
    """One of the current user's studies, with each condition's job and progress."""
    try:
        study, conditions = studies.get_study(session, user.id, str(study_id))
    except JobNotFound as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error)) from error
    return _out(study, conditions, studies.plot_names(settings.artifacts_dir, study.id))


@router.post(
    "/{study_id}/cancel",
    responses={**_NOT_FOUND, 409: {"model": ErrorOut, "description": "The study has ended already."}},
)
def cancel_study(study_id: UUID, session: SessionDep, user: CurrentUser) -> StudyOut:
    """Cancel the study and every condition still queued or running (running ones stop within seconds)."""
    try:
        study, conditions = studies.cancel_study(session, user.id, str(study_id))
    except JobNotFound as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error)) from error
    except JobFinished as error:
        raise HTTPException(status.HTTP_409_CONFLICT, str(error)) from error
    return _out(study, conditions, [])


@router.get(
    "/{study_id}/results/{name:path}",
    responses={
        404: {"model": ErrorOut, "description": "No such study of yours, or no such result."},
        409: {"model": ErrorOut, "description": "The study has not been compared (yet); the detail says where it is."},
    },
    response_class=FileResponse,
)
def get_result(
    study_id: UUID,
    name: Annotated[str, Path(description=_RESULT_NAMES)],
    session: SessionDep,
    settings: SettingsDep,
    user: CurrentUser,
) -> FileResponse:
    """A compared study's analysis (JSON: per-condition figures with confidence intervals, the comparisons with
    Holm-corrected tests and their sentences, Fitts slopes, the grid), report, tidy trials or a plot."""
    plot = name.removeprefix("plots/") if name.startswith("plots/") else None
    if plot is not None and re.fullmatch(_PLOT_NAME, plot) is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"study {study_id} has no {name}")
    if plot is None and name not in _MEDIA_TYPES:
        listed = ", ".join([*_MEDIA_TYPES, "plots/<name>"])
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no study result {name!r}; results: {listed}")
    try:
        path = studies.result_file(session, settings.artifacts_dir, user.id, str(study_id), name)
    except (JobNotFound, ResultNotFound) as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error)) from error
    except ResultsNotReady as error:
        raise HTTPException(status.HTTP_409_CONFLICT, str(error)) from error
    if plot is not None:
        return FileResponse(path, media_type="image/svg+xml")
    media_type, download = _MEDIA_TYPES[name]
    return FileResponse(path, media_type=media_type, filename=path.name if download else None)
