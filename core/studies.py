"""A design study's jobs: the study job (kind ``study``) and its conditions' evaluation jobs, which point at it.

The API stores them together and sends the conditions as one Celery group, so that every worker consuming the
queue takes a share. The study job is sent once its last condition has ended (`send_if_ready`), by the worker
that ended it or by the API that cancelled it, and again by the sweep for lost jobs should that message be
lost; duplicate messages are harmless, since only one delivery can claim the job.
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import timedelta

from sqlalchemy import select
from sqlalchemy.orm import Session

from core.models import Job, JobKind, JobStatus, utc_now
from core.queue import JobQueue

#: A condition has ended when it is in one of these states with its end stamped (a cancelled one stamps its end
#: once its worker has stopped it).
ENDED = (JobStatus.SUCCEEDED.value, JobStatus.FAILED.value, JobStatus.CANCELLED.value)


def conditions(session: Session, study_id: str) -> Sequence[Job]:
    """The study's condition jobs, in the order they were planned."""
    planned = select(Job).where(Job.parent_id == study_id).order_by(Job.created_at, Job.id)
    return session.scalars(planned.execution_options(populate_existing=True)).all()


def all_ended(jobs: Sequence[Job]) -> bool:
    return bool(jobs) and all(job.status in ENDED and job.finished_at is not None for job in jobs)


def ready(session: Session, study_id: str) -> bool:
    """Whether the study job is queued and its conditions have all ended, so that it can compare them."""
    study = session.get(Job, study_id, populate_existing=True)
    if study is None or study.kind != JobKind.STUDY or study.status != JobStatus.QUEUED:
        return False
    return all_ended(conditions(session, study_id))


def send_if_ready(session: Session, queue: JobQueue, study_id: str) -> bool:
    """Send the study job if its last condition has ended; whether it was sent."""
    if not ready(session, study_id):
        return False
    queue.enqueue(study_id)
    return True


def waiting_studies(session: Session, *, idle_s: float) -> list[str]:
    """Queued studies whose conditions all ended more than ``idle_s`` ago: their message was lost (its sender
    died in between), so the sweep sends them again."""
    deadline = utc_now() - timedelta(seconds=idle_s)
    queued = select(Job).where((Job.kind == JobKind.STUDY.value) & (Job.status == JobStatus.QUEUED.value))
    waiting = []
    for study in session.scalars(queued).all():
        jobs = conditions(session, study.id)
        if all_ended(jobs) and max(job.finished_at for job in jobs if job.finished_at is not None) < deadline:
            waiting.append(study.id)
    return waiting
