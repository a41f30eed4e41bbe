"""A job's states as the worker moves them, on a real database (SQLite and PostgreSQL), without the worker."""

from __future__ import annotations

import uuid
from datetime import timedelta
from pathlib import Path

import pytest
from sqlalchemy.orm import Session

from backend.schemas import EvaluateTaskIn, JobOut
from backend.services.jobs import Limits, QueueUnavailable, cancel_job, submit_evaluate_job
from backend.services.tasks import TaskCatalog
from backend.services.users import create_user
from core.models import Job, JobKind, JobStatus, utc_now
from core.queue import JobQueue
from core.settings import Settings
from worker.jobs import (
    Standing,
    claim_job,
    finish,
    finish_lost_cancellations,
    heartbeat,
    json_safe,
    release,
    requeue_lost_jobs,
)


def new_user_id(session: Session) -> int:
    # The PostgreSQL database is shared by the whole test session.
    return create_user(session, f"user-{uuid.uuid4().hex[:12]}").user.id


@pytest.fixture
def job(session: Session) -> Job:
    queued = Job(owner_id=new_user_id(session), kind=JobKind.TRAIN.value, config={})
    session.add(queued)
    session.commit()
    return queued


def reread(session: Session, job: Job) -> Job:
    session.refresh(job)
    return job


def test_a_job_is_claimed_once(session: Session, job: Job) -> None:
    first = claim_job(session, job.id, worker="celery@a")
    second = claim_job(session, job.id, worker="celery@b")
    assert first is not None and first.attempt == 1
    assert second is None
    claimed = reread(session, job)
    assert (claimed.status, claimed.attempts, claimed.progress["worker"]) == ("running", 1, "celery@a")
    assert claimed.started_at is not None
    assert claim_job(session, "00000000-0000-4000-8000-000000000000", worker="celery@a") is None


def test_a_running_job_is_cancelling_until_its_worker_finishes_it(session: Session, job: Job) -> None:
    claim = claim_job(session, job.id, worker="celery@a")
    assert claim is not None
    assert heartbeat(session, claim, {"steps_done": 10}) is Standing.HELD
    assert reread(session, job).progress["steps_done"] == 10
    cancel_job(session, job.owner_id, job.id)
    assert JobOut.model_validate(reread(session, job)).status == "cancelling"
    assert heartbeat(session, claim, {"steps_done": 20}) is Standing.CANCELLED
    assert finish(session, claim, JobStatus.SUCCEEDED, {"steps_done": 30}) == "cancelled"
    ended = reread(session, job)
    assert (ended.status, ended.progress["steps_done"]) == ("cancelled", 30) and ended.finished_at is not None
    assert JobOut.model_validate(ended).status == "cancelled"


def test_a_cancelling_job_whose_worker_died_is_finished_by_the_sweep(session: Session, job: Job) -> None:
    assert claim_job(session, job.id, worker="celery@a") is not None
    cancel_job(session, job.owner_id, job.id)
    finish_lost_cancellations(session, lost_after_s=30)
    assert JobOut.model_validate(reread(session, job)).status == "cancelling"
    job.progress = {**job.progress, "updated_at": (utc_now() - timedelta(seconds=60)).isoformat()}
    session.commit()
    assert finish_lost_cancellations(session, lost_after_s=30) >= 1
    assert JobOut.model_validate(reread(session, job)).status == "cancelled"


def test_a_silent_job_is_requeued_then_failed_after_its_last_attempt(session: Session, job: Job) -> None:
    def silence() -> None:
        session.refresh(job)
        job.progress = {**job.progress, "updated_at": (utc_now() - timedelta(seconds=60)).isoformat()}
        session.commit()

    first = claim_job(session, job.id, worker="celery@a")
    assert first is not None
    assert job.id not in requeue_lost_jobs(session, lost_after_s=30, max_attempts=2)
    silence()
    assert job.id in requeue_lost_jobs(session, lost_after_s=30, max_attempts=2)
    assert reread(session, job).status == "queued"
    # The lost worker learns it no longer holds the job, and cannot finish it.
    assert heartbeat(session, first, {}) is Standing.LOST
    second = claim_job(session, job.id, worker="celery@b")
    assert second is not None and second.attempt == 2
    assert finish(session, first, JobStatus.SUCCEEDED, {}) is None
    silence()
    assert job.id not in requeue_lost_jobs(session, lost_after_s=30, max_attempts=2)
    failed = reread(session, job)
    assert failed.status == "failed" and failed.finished_at is not None
    assert failed.error == "gave up after 2 starts: each time its worker was lost (last: celery@b)"


def test_a_job_stopped_by_its_workers_shutdown_is_queued_again_without_spending_an_attempt(
    session: Session, job: Job
) -> None:
    first = claim_job(session, job.id, worker="celery@a")
    assert first is not None
    assert heartbeat(session, first, {**first.progress, "steps_done": 128}) is Standing.HELD
    assert not release(session, job.id, worker="celery@b")  # not that worker's job
    assert release(session, job.id, worker="celery@a")
    released = reread(session, job)
    assert (released.status, released.attempts, released.progress["steps_done"]) == ("queued", 0, 128)
    assert not release(session, job.id, worker="celery@a")  # queued already
    second = claim_job(session, job.id, worker="celery@b")
    assert second is not None and second.attempt == 1
    # Only a start that was lost counts toward the limit.
    session.refresh(job)
    job.progress = {**job.progress, "updated_at": (utc_now() - timedelta(seconds=60)).isoformat()}
    session.commit()
    assert job.id in requeue_lost_jobs(session, lost_after_s=30, max_attempts=2)


def test_a_stopping_workers_sweep_spares_its_own_silent_job_for_it_to_give_back(session: Session, job: Job) -> None:
    assert claim_job(session, job.id, worker="celery@a") is not None
    session.refresh(job)
    job.progress = {**job.progress, "updated_at": (utc_now() - timedelta(seconds=60)).isoformat()}
    session.commit()
    assert job.id not in requeue_lost_jobs(session, lost_after_s=30, max_attempts=2, sparing="celery@a")
    assert reread(session, job).status == "running"
    assert release(session, job.id, worker="celery@a")
    assert (reread(session, job).status, job.attempts) == ("queued", 0)


def test_another_workers_sweep_requeues_a_silent_job(session: Session, job: Job) -> None:
    assert claim_job(session, job.id, worker="celery@a") is not None
    session.refresh(job)
    job.progress = {**job.progress, "updated_at": (utc_now() - timedelta(seconds=60)).isoformat()}
    session.commit()
    assert job.id in requeue_lost_jobs(session, lost_after_s=30, max_attempts=2, sparing="celery@b")
    assert (reread(session, job).status, job.attempts) == ("queued", 1)


def test_a_job_cancelled_while_its_worker_stops_stays_cancelled(session: Session, job: Job) -> None:
    assert claim_job(session, job.id, worker="celery@a") is not None
    cancel_job(session, job.owner_id, job.id)
    assert not release(session, job.id, worker="celery@a")
    assert reread(session, job).status == "cancelled"


def test_json_safe_drops_non_finite_numbers() -> None:
    assert json_safe({"eta_s": float("inf"), "m": [float("nan"), 1.5]}) == {"eta_s": None, "m": [None, 1.5]}


def test_a_job_the_queue_does_not_take_is_marked_failed(tmp_path: Path, session: Session) -> None:
    # Nothing listens on port 1.
    unreachable = Settings(simuser_data_dir=tmp_path / "data", redis_url="redis://127.0.0.1:1/0")
    queue = JobQueue.from_settings(unreachable)
    owner_id = new_user_id(session)
    with pytest.raises(QueueUnavailable, match=r"^the job queue is unreachable"):
        task = EvaluateTaskIn(user="shipped:pointing")
        limits, tasks = Limits.from_settings(unreachable), TaskCatalog(unreachable.task_describe_timeout_s)
        submit_evaluate_job(session, queue, limits, tasks, owner_id=owner_id, task=task)
    queue.close()
    (stored,) = session.query(Job).filter(Job.owner_id == owner_id).all()
    assert (stored.status, stored.error) == ("failed", "the job queue did not take the job; submit it again")
