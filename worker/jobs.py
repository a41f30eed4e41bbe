"""A job's life in the database, as the workers see it: claim, heartbeat, finish, and recovery of lost jobs.

Every change is a conditional UPDATE on (status, attempts), so that two deliveries of one job, a cancel from
the API and a sweep by another worker cannot both win: the row says who holds the job. ``attempts`` counts
the starts; a worker holds the job while it is running with the attempt that worker started.
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass
from datetime import datetime, timedelta
from enum import StrEnum
from typing import Any, cast

from sqlalchemy import ColumnElement, CursorResult, select, update
from sqlalchemy.orm import Session

from core import studies
from core.models import Job, JobKind, JobStatus, utc_now

logger = logging.getLogger(__name__)

#: Progress keys the worker maintains on every job, besides what its kind reports.
WORKER_KEY = "worker"
UPDATED_AT_KEY = "updated_at"
_MAX_ERROR_CHARS = 500


@dataclass(frozen=True)
class Claim:
    """A job this worker now holds: what it needs to run it, and the attempt that proves it holds it."""

    job_id: str
    owner_id: int
    kind: str
    config: dict[str, Any]
    progress: dict[str, Any]
    attempt: int
    device_id: str | None = None
    #: The study this job is a condition of.
    parent_id: str | None = None


class Standing(StrEnum):
    """What a heartbeat learns about the job it holds."""

    HELD = "held"
    CANCELLED = "cancelled"
    LOST = "lost"
    """The job was requeued (this worker was presumed dead) or taken by another start."""


def one_line(error: BaseException) -> str:
    """An error as one short line for the job row; the traceback goes to the worker's log."""
    text = str(error).strip().splitlines()
    message = text[0] if text else type(error).__name__
    return message[:_MAX_ERROR_CHARS]


#: An absolute path of two or more parts, as error messages of libraries quote them.
_ABSOLUTE_PATH = re.compile(r"(?<![\w.:/])(?:/[^\s/'\"():,;]+){2,}/?")


def without_paths(message: str) -> str:
    """``message`` with every absolute path cut to its last part: a job's error is shown to its owner, and must
    not tell them where anything lives on the server or which files exist there."""
    return _ABSOLUTE_PATH.sub(lambda match: match.group(0).rstrip("/").rsplit("/", 1)[-1], message)


def json_safe(value: Any) -> Any:
    """``value`` with non-finite floats as None: JSON columns hold neither inf nor NaN."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {key: json_safe(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(item) for item in value]
    return value


def _held(job_id: str, status: JobStatus, attempt: int) -> ColumnElement[bool]:
    return (Job.id == job_id) & (Job.status == status.value) & (Job.attempts == attempt)


def _update(session: Session, condition: ColumnElement[bool], **values: Any) -> int:
    """UPDATE the jobs that meet ``condition``; returns how many rows changed (uncommitted)."""
    statement = update(Job).where(condition).values(**values).execution_options(synchronize_session=False)
    return cast(CursorResult[Any], session.execute(statement)).rowcount


def claim_job(session: Session, job_id: str, *, worker: str) -> Claim | None:
    """Take a queued job: mark it running with one more attempt; None (and nothing changed) for any other job."""
    job = session.get(Job, job_id, populate_existing=True)
    if job is None:
        logger.warning("job %s does not exist; dropping its message", job_id)
        return None
    if job.status != JobStatus.QUEUED:
        # A finished or cancelled job, or a duplicate delivery of one that another start holds.
        logger.info("job %s is %s; leaving it alone", job_id, job.status)
        return None
    if job.kind == JobKind.STUDY and not studies.all_ended(studies.conditions(session, job_id)):
        # Sent early (a duplicate): the study compares its conditions once they have all ended.
        logger.info("study %s still has conditions to run; leaving it queued", job_id)
        return None
    now = utc_now()
    progress = {**job.progress, WORKER_KEY: worker, UPDATED_AT_KEY: now.isoformat()}
    attempt = job.attempts + 1
    claimed = _update(
        session,
        _held(job_id, JobStatus.QUEUED, job.attempts),
        status=JobStatus.RUNNING.value,
        attempts=attempt,
        started_at=job.started_at or now,
        progress=progress,
    )
    session.commit()
    if claimed != 1:
        logger.info("job %s was taken or cancelled while being claimed", job_id)
        return None
    return Claim(job.id, job.owner_id, job.kind, dict(job.config), progress, attempt, job.device_id, job.parent_id)


def heartbeat(session: Session, claim: Claim, progress: dict[str, Any]) -> Standing:
    """Save ``progress`` (stamped now) if this worker still holds the job; say whether it does."""
    stamped = json_safe({**progress, UPDATED_AT_KEY: utc_now().isoformat()})
    saved = _update(session, _held(claim.job_id, JobStatus.RUNNING, claim.attempt), progress=stamped)
    session.commit()
    if saved == 1:
        return Standing.HELD
    status = session.scalar(select(Job.status).where(Job.id == claim.job_id))
    return Standing.CANCELLED if status == JobStatus.CANCELLED else Standing.LOST


def finish(
    session: Session, claim: Claim, status: JobStatus, progress: dict[str, Any], error: str | None = None
) -> str | None:
    """End a held job with ``status``; a job cancelled meanwhile stays cancelled, now finished, with the final
    progress.

    Returns the status the job ends with, or None when this worker no longer held it.
    """
    stamped = json_safe({**progress, UPDATED_AT_KEY: utc_now().isoformat()})
    ended = _update(
        session,
        _held(claim.job_id, JobStatus.RUNNING, claim.attempt),
        status=status.value,
        error=error,
        finished_at=utc_now(),
        progress=stamped,
    )
    if ended == 1:
        session.commit()
        return status.value
    recorded = _update(
        session, _held(claim.job_id, JobStatus.CANCELLED, claim.attempt), finished_at=utc_now(), progress=stamped
    )
    session.commit()
    return JobStatus.CANCELLED.value if recorded == 1 else None


def release(session: Session, job_id: str, *, worker: str) -> bool:
    """Put a job back in the queue that ``worker`` stopped at its warm shutdown and left running; call it once
    that worker's pool has finished, so that nothing holds the job any more. False for any other job.

    The attempt is given back: a graceful stop is no lost worker, so it does not count toward the starts after
    which `requeue_lost_jobs` gives up.
    """
    job = session.get(Job, job_id, populate_existing=True)
    if job is None or job.status != JobStatus.RUNNING or job.progress.get(WORKER_KEY) != worker:
        return False
    released = _update(
        session,
        _held(job_id, JobStatus.RUNNING, job.attempts),
        status=JobStatus.QUEUED.value,
        attempts=job.attempts - 1,
    )
    session.commit()
    return released == 1


def fail_if_running(session: Session, job_id: str, error: str) -> None:
    """Fail a running job whatever attempt holds it: its worker process was killed for good (hard time limit)."""
    _update(
        session,
        (Job.id == job_id) & (Job.status == JobStatus.RUNNING.value),
        status=JobStatus.FAILED.value,
        error=error,
        finished_at=utc_now(),
    )
    session.commit()


def _last_heard(job: Job) -> datetime | None:
    stamp = job.progress.get(UPDATED_AT_KEY)
    if isinstance(stamp, str):
        try:
            return datetime.fromisoformat(stamp)
        except ValueError:
            pass
    return job.started_at


def requeue_lost_jobs(
    session: Session, *, lost_after_s: float, max_attempts: int, sparing: str | None = None
) -> list[str]:
    """Set running jobs silent for ``lost_after_s`` back to queued (or failed after ``max_attempts`` starts).

    Returns the ids to enqueue again. A worker that was only slow learns at its next heartbeat that it lost
    the job, and stops. The jobs of worker ``sparing`` are left alone: it is the sweeping worker, shutting down,
    and it gives them back itself (`release`), attempt included, once its pool has finished.
    """
    deadline = utc_now() - timedelta(seconds=lost_after_s)
    requeued = []
    running = select(Job).where(Job.status == JobStatus.RUNNING.value).execution_options(populate_existing=True)
    for job in session.scalars(running).all():
        heard = _last_heard(job)
        if heard is not None and heard > deadline:
            continue
        worker = job.progress.get(WORKER_KEY, "an unknown worker")
        if sparing is not None and worker == sparing:
            continue
        if job.attempts >= max_attempts:
            values: dict[str, Any] = {
                "status": JobStatus.FAILED.value,
                "finished_at": utc_now(),
                "error": f"gave up after {job.attempts} starts: each time its worker was lost (last: {worker})",
            }
        else:
            values = {"status": JobStatus.QUEUED.value}
        changed = _update(session, _held(job.id, JobStatus.RUNNING, job.attempts), **values)
        if changed == 1 and values["status"] == JobStatus.QUEUED.value:
            logger.warning("job %s lost its worker %s (silent since %s); requeued", job.id, worker, heard)
            requeued.append(job.id)
        elif changed == 1:
            logger.error("job %s failed: %s", job.id, values["error"])
    session.commit()
    return requeued


def finish_lost_cancellations(session: Session, *, lost_after_s: float) -> int:
    """Finish the cancelling jobs (cancelled, not finished) silent for ``lost_after_s``: their worker died
    before it stopped them. Returns how many."""
    deadline = utc_now() - timedelta(seconds=lost_after_s)
    cancelling = (
        select(Job)
        .where((Job.status == JobStatus.CANCELLED.value) & Job.finished_at.is_(None))
        .execution_options(populate_existing=True)
    )
    finished = 0
    for job in session.scalars(cancelling).all():
        heard = _last_heard(job)
        if heard is None or heard <= deadline:
            finished += _update(session, _held(job.id, JobStatus.CANCELLED, job.attempts), finished_at=utc_now())
    session.commit()
    return finished


def unqueue(session: Session, job_id: str) -> None:
    """Undo `requeue_lost_jobs` for one job whose message could not be sent, so that the next sweep retries."""
    _update(session, (Job.id == job_id) & (Job.status == JobStatus.QUEUED.value), status=JobStatus.RUNNING.value)
    session.commit()
