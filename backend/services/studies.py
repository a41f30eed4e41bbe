"""Design studies: planned (``python -m sim.studies.spec`` in a child process), each condition checked as the
evaluation job it becomes, stored with the study job as their parent, and the conditions sent as one group.

A study job (kind ``study``) runs once its conditions have all ended (`core.studies`): the worker that takes it
compares the conditions that succeeded and writes the analysis, the report and the tidy trials.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pydantic import ValidationError
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.schemas import EvaluateTaskIn, StudyIn
from backend.services import jobs, quotas
from backend.services.jobs import JobInvalid, JobNotFound, JobRejected, Limits, QueueUnavailable
from backend.services.tasks import PLACEMENT_PARAMETERS, FieldError, TaskCatalog
from core import studies
from core.job_config import request_problems
from core.job_files import JobFiles
from core.models import Job, JobKind, JobStatus, utc_now
from core.queue import JobQueue

logger = logging.getLogger(__name__)

#: What a study's comparison writes, by the name the API serves it under (`sim.studies.run`'s names).
RESULT_FILES = {
    "analysis": "analysis.json",
    "report.html": "report.html",
    "report.pdf": "report.pdf",
    "trials.csv": "trials.csv",
    "trials.parquet": "trials.parquet",
}


def plan_study(study: StudyIn, catalog: TaskCatalog, *, timeout_s: float) -> dict[str, Any]:
    """The study's plan as ``python -m sim.studies.spec`` expands it: its name, baseline and conditions (each a
    name, the evaluation it runs and its grid values). `JobRejected` with the planner's reason."""
    request = study.model_dump(mode="json", exclude_none=True)
    problems = request_problems(request, "study")
    if problems:
        raise JobRejected("; ".join(problems[:3]))
    defaults: dict[str, Any] = {}
    for task in catalog.describe().tasks:
        properties = task.parameters.get("properties", {}) if task.takes_devices else {}
        for parameter in PLACEMENT_PARAMETERS.values():
            if "default" in properties.get(parameter, {}):
                defaults.setdefault(parameter, properties[parameter]["default"])
    try:
        return jobs.run_checker("sim.studies.spec", {"study": request, "task_defaults": defaults}, timeout_s=timeout_s,
                                check="the study's plan", checker="the study planner", answer="plan")  # fmt: skip
    except JobRejected as rejected:
        raise JobRejected(f"study: {rejected}") from None


def _condition_job(session: Session, catalog: TaskCatalog, owner_id: int, index: int, condition: dict[str, Any]) -> Job:
    """The evaluation job of one planned condition; errors name the condition."""
    where = f"conditions[{index}] ({condition['name']!r})"
    try:
        task = EvaluateTaskIn.model_validate(condition["evaluation"])
    except ValidationError as error:
        raise JobInvalid(
            [_located(where, dict(problem)) for problem in error.errors(include_url=False, include_context=False)]
        ) from None
    try:
        job = jobs.prepare_evaluate_job(session, catalog, owner_id=owner_id, task=task)
    except JobInvalid as invalid:
        raise JobInvalid([_located(where, problem) for problem in invalid.errors]) from None
    except JobRejected as rejected:
        raise JobRejected(f"{where}: {rejected}") from None
    job.condition = str(condition["name"])
    return job


def _located(where: str, problem: FieldError) -> FieldError:
    loc = tuple(part for part in problem.get("loc", ()) if part != "task")
    return {**problem, "loc": ("body", where, *loc)}


def submit_study(
    session: Session, queue: JobQueue, limits: Limits, catalog: TaskCatalog, *, owner_id: int, study: StudyIn
) -> Job:
    """Plan the study, check every condition as the evaluation it becomes and the owner's quotas, store the study
    job with its conditions, commit, then send the conditions as one group."""
    plan = plan_study(study, catalog, timeout_s=limits.check_timeout_s)
    conditions = [_condition_job(session, catalog, owner_id, i, c) for i, c in enumerate(plan["conditions"])]
    episodes = sum(int(job.config["episodes"]) for job in conditions)
    quotas.check_job(session, limits.artifacts_dir, owner_id, limits.quotas, kind=JobKind.STUDY, episodes=episodes)
    config = {
        "name": plan["name"],
        "baseline": plan.get("baseline"),
        "seed": study.seed,
        "request": study.model_dump(mode="json", exclude_none=True),
    }
    parent = Job(owner_id=owner_id, kind=JobKind.STUDY.value, config=config)
    session.add(parent)
    session.flush()
    for job in conditions:
        job.parent_id = parent.id
        session.add(job)
    session.flush()
    parent.config = {
        **config,
        "conditions": [
            {"name": job.condition, "job_id": job.id, "parameters": planned["parameters"]}
            for job, planned in zip(conditions, plan["conditions"], strict=True)
        ],
    }
    session.commit()
    try:
        queue.enqueue_all([job.id for job in conditions])
    except Exception as error:
        logger.exception("could not send study %s", parent.id)
        now, reason = utc_now(), "the job queue did not take the study; submit it again"
        for job in (parent, *conditions):
            job.status, job.finished_at, job.error = JobStatus.FAILED.value, now, reason
        session.commit()
        raise QueueUnavailable(f"the job queue is unreachable ({type(error).__name__})") from error
    return parent


def power_estimate(
    session: Session,
    artifacts_dir: Path,
    owner_id: int,
    pilot_job_id: str,
    *,
    difference_s: float,
    alpha: float,
    power: float,
    timeout_s: float,
) -> dict[str, Any]:
    """Episodes per condition to detect ``difference_s`` in mean trial time, from the owner's succeeded evaluation
    ``pilot_job_id`` (``python -m sim.studies.power`` in a child process). `JobRejected` for an unusable pilot."""
    pilot = session.get(Job, pilot_job_id)
    if pilot is None or pilot.owner_id != owner_id or pilot.kind != JobKind.EVALUATE:
        raise JobRejected(f"pilot: no evaluation job {pilot_job_id} in your account")
    if pilot.status != JobStatus.SUCCEEDED:
        raise JobRejected(f"pilot: evaluation job {pilot_job_id} is {pilot.status}; use it once it has succeeded")
    results_dir = JobFiles.of(artifacts_dir, pilot.id).results_dir
    request = {"results_dir": str(results_dir), "difference_s": difference_s, "alpha": alpha, "power": power}
    try:
        return jobs.run_checker("sim.studies.power", request, timeout_s=timeout_s, check="the power estimate",
                                checker="the power estimate", answer="estimate")  # fmt: skip
    except JobRejected as rejected:
        raise JobRejected(f"pilot {pilot_job_id}: {rejected}") from None


def get_study(session: Session, owner_id: int, study_id: str) -> tuple[Job, Sequence[Job]]:
    """The owner's study job and its conditions' jobs; another user's study reads as missing."""
    study = session.get(Job, study_id)
    if study is None or study.owner_id != owner_id or study.kind != JobKind.STUDY:
        raise JobNotFound(f"no study {study_id} in your account")
    return study, studies.conditions(session, study_id)


def list_studies(session: Session, owner_id: int, *, limit: int, offset: int) -> Sequence[Job]:
    """The owner's studies, newest first."""
    page = (
        select(Job)
        .where((Job.owner_id == owner_id) & (Job.kind == JobKind.STUDY.value))
        .order_by(Job.created_at.desc(), Job.id.desc())
        .limit(limit)
        .offset(offset)
    )
    return session.scalars(page).all()


def cancel_study(session: Session, owner_id: int, study_id: str) -> tuple[Job, Sequence[Job]]:
    """Cancel the study and every condition still queued or running; the ones that ended stay as they are."""
    study, conditions = get_study(session, owner_id, study_id)
    for job in (study, *conditions):
        if job.status in (JobStatus.QUEUED, JobStatus.RUNNING):
            with contextlib.suppress(jobs.JobFinished):  # it ended meanwhile
                jobs.cancel_job(session, owner_id, job.id)
    session.refresh(study)
    if study.status != JobStatus.CANCELLED:
        raise jobs.JobFinished(f"study {study_id} has {study.status} already; only a study under way can be cancelled")
    return get_study(session, owner_id, study_id)


def study_state(study: Job, conditions: Sequence[Job]) -> str:
    """What a designer sees: ``running`` once a condition has started (the study job waits queued meanwhile),
    ``comparing`` while the study job runs, ``cancelling`` until every cancelled condition has stopped, else the
    study job's own state."""
    if study.status == JobStatus.QUEUED and any(job.status != JobStatus.QUEUED for job in conditions):
        return "running"  # between two conditions too, and until a worker takes the comparison
    if study.status == JobStatus.RUNNING:
        return "comparing"
    stopping = [job for job in (study, *conditions) if job.status == JobStatus.CANCELLED and job.finished_at is None]
    if study.status == JobStatus.CANCELLED and stopping:
        return "cancelling"  # until the last running condition has stopped
    return str(study.status)


def result_file(session: Session, artifacts_dir: Path, owner_id: int, study_id: str, name: str) -> Path:
    """The result ``name`` (a key of `RESULT_FILES`, or ``plots/<name>.svg``) of the owner's compared study."""
    study, _ = get_study(session, owner_id, study_id)
    if study.status != JobStatus.SUCCEEDED:
        reason = f" ({study.error})" if study.status == JobStatus.FAILED and study.error else ""
        raise jobs.ResultsNotReady(
            f"study {study_id} is {study_state(study, [])}{reason}; its results exist once its conditions are compared"
        )
    files = JobFiles.of(artifacts_dir, study.id)
    path = files.plot(name.removeprefix("plots/")) if name.startswith("plots/") else files.result(RESULT_FILES[name])
    if not path.is_file():
        raise jobs.ResultNotFound(f"study {study_id} has no {name}")
    return path


def plot_names(artifacts_dir: Path, study_id: str) -> list[str]:
    return JobFiles.of(artifacts_dir, study_id).plot_names()
