"""The task ``run_job(job_id)``: load the job, run it with `sim`, keep its row up to date.

A delivery runs the job only if it can claim it (`worker.jobs.claim_job`), so duplicates and cancelled or
finished jobs are left alone. While it runs, a heartbeat thread saves the progress every
``job_heartbeat_s`` and watches the row: a cancel (or losing the job to a requeue) sets the training's stop
flag, and training stops at its next step with a checkpoint written. The worker's warm shutdown sets it too
(`worker.lifecycle`); the stopped job then goes back to the queue and resumes on the next worker.
"""

from __future__ import annotations

import logging
import shutil
import threading
import time
from pathlib import Path
from types import TracebackType
from typing import Any, cast

from celery import Task, shared_task
from celery.exceptions import SoftTimeLimitExceeded, TimeLimitExceeded
from sqlalchemy.exc import OperationalError, SQLAlchemyError
from sqlalchemy.orm import Session, sessionmaker

from core import studies
from core.job_config import request_problems
from core.job_files import MODEL, JobFiles
from core.models import Device, Job, JobKind, JobStatus
from core.queue import RUN_JOB, JobQueue
from core.storage import PREVIEW_SUFFIX, ArtifactStore
from sim.config import ConfigError, RunConfig, from_mapping
from sim.distillation import distill
from sim.evaluation import evaluate
from sim.monitor import EvaluationStopped
from sim.studies.run import ConditionResults, compare_conditions
from sim.training import Progress, train
from sim.user import SHIPPED_USERS, latest_checkpoint, shipped_users
from worker.app import WorkerApp
from worker.jobs import Claim, Standing, claim_job, fail_if_running, finish, heartbeat, one_line, without_paths
from worker.lifecycle import worker_stopping

logger = logging.getLogger(__name__)

#: How an evaluation names its user: a shipped one, or (a job id) a training job of the same owner.
SHIPPED_PREFIX = "shipped:"


class JobError(ValueError):
    """The job cannot run as asked; the message is its one-line reason."""


class JobTask(Task):
    """Fails the job when the pool kills it at the hard time limit (Celery calls this in the main process)."""

    def on_failure(self, exc: BaseException, task_id: str, args: Any, kwargs: Any, einfo: Any) -> None:
        if isinstance(exc, TimeLimitExceeded) and args:
            app = cast(WorkerApp, self.app)
            limit_s = app.settings.job_hard_time_limit_s
            with app.session_factory()() as session:
                fail_if_running(session, str(args[0]), f"killed at the hard time limit of {limit_s:g} s")


class Heartbeat:
    """A thread that saves the latest progress every ``interval_s`` and sets ``stop`` when the job is lost or
    cancelled, or when the worker shuts down (then ``interrupted`` is true).

    The training hook only records progress in memory: rollouts with vision take minutes, and an
    evaluation reports nothing until it ends, yet the row must show the worker alive every few seconds.
    """

    def __init__(self, sessions: sessionmaker[Session], claim: Claim, interval_s: float) -> None:
        self.sessions = sessions
        self.claim = claim
        self.interval_s = interval_s
        self.stop = threading.Event()
        self.standing = Standing.HELD
        self.interrupted = False
        self._progress = dict(claim.progress)
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._beat, name=f"heartbeat-{claim.job_id}", daemon=True)

    def record(self, **fields: Any) -> None:
        """Merge ``fields`` into the progress the next beat saves."""
        with self._lock:
            self._progress.update(fields)

    def record_training(self, progress: Progress) -> None:
        """`sim.training.train`'s progress hook."""
        self.record(
            steps_done=progress.steps_done,
            total_steps=progress.total_steps,
            steps_per_s=round(progress.steps_per_s, 1),
            eta_s=round(progress.eta_s, 1),
            metrics=progress.metrics,
        )

    def progress(self) -> dict[str, Any]:
        """The latest progress."""
        with self._lock:
            return dict(self._progress)

    def _beat(self) -> None:
        while not self._done.wait(self.interval_s):
            if not self.interrupted and worker_stopping():
                logger.info("job %s: the worker is shutting down; stopping the job", self.claim.job_id)
                self.interrupted = True
                self.stop.set()
            # Beating on while the job stops: its checkpoint may take a while, and the job must not pass for lost.
            try:
                with self.sessions() as session:
                    standing = heartbeat(session, self.claim, self.progress())
            except SQLAlchemyError as error:
                logger.warning("job %s: heartbeat failed (%s); trying again", self.claim.job_id, one_line(error))
                continue
            if standing is not Standing.HELD:
                logger.info("job %s is %s; stopping it", self.claim.job_id, standing.value)
                self.standing = standing
                self.stop.set()
                return

    def __enter__(self) -> Heartbeat:
        self._thread.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, traceback: TracebackType | None
    ) -> None:
        self._done.set()
        self._thread.join()


class _Stopped(Exception):
    """An evaluation saw the stop flag between two episodes."""


@shared_task(
    name=RUN_JOB,
    bind=True,
    base=JobTask,
    # The database was unreachable before the job was claimed or after it ended: try the delivery again.
    autoretry_for=(OperationalError,),
    retry_backoff=True,
    max_retries=5,
)
def run_job(self: JobTask, job_id: str) -> None:
    """Run the job ``job_id`` if it is queued; anything else about it is left as it is."""
    app = cast(WorkerApp, self.app)
    sessions = app.session_factory()
    with sessions() as session:
        claim = claim_job(session, job_id, worker=self.request.hostname or "worker")
    if claim is None:
        return
    if worker_stopping():
        # Received while this worker shuts down: claimed, so that its main process or a sweep queues it again.
        logger.info("job %s: not started, the worker is shutting down; it goes back to the queue", claim.job_id)
        return
    logger.info("job %s (%s): attempt %d", claim.job_id, claim.kind, claim.attempt)
    files = JobFiles.of(app.settings.artifacts_dir, claim.job_id)
    status, error = JobStatus.SUCCEEDED, None
    stopped = False
    soft_limit_s = app.settings.job_soft_time_limit_s
    with Heartbeat(sessions, claim, app.settings.job_heartbeat_s) as beat:
        try:
            if claim.kind == JobKind.TRAIN:
                stopped = _train(claim, files, beat, sessions, app.settings.artifacts_dir)
            elif claim.kind == JobKind.STUDY:
                _compare(claim, files, beat, sessions, app.settings.artifacts_dir)
            else:
                _evaluate(claim, files, beat, sessions, app.settings.artifacts_dir)
        except (_Stopped, EvaluationStopped):
            stopped = True  # cancelled (`finish` keeps it so and stamps its end), or the worker shuts down
        except SoftTimeLimitExceeded:
            status, error = JobStatus.FAILED, f"ran past the soft time limit of {soft_limit_s:g} s"
        except (ConfigError, JobError) as raised:
            status, error = JobStatus.FAILED, without_paths(one_line(raised))
        except Exception as raised:
            logger.exception("job %s failed", claim.job_id)
            status, error = JobStatus.FAILED, without_paths(f"{type(raised).__name__}: {one_line(raised)}")
    if beat.standing is Standing.LOST:
        logger.warning("job %s was requeued while this worker ran it; leaving it to the new start", claim.job_id)
        return
    if stopped and beat.interrupted and _hand_back(sessions, claim, beat.progress()):
        return
    with sessions() as session:
        ended = finish(session, claim, status, beat.progress(), error)
        logger.info("job %s ended %s%s", claim.job_id, ended, f": {error}" if error else "")
        if (
            ended is not None
            and claim.parent_id is not None
            and studies.send_if_ready(session, JobQueue(app), claim.parent_id)
        ):
            logger.info("study %s: its last condition has ended; comparing them", claim.parent_id)


def _hand_back(sessions: sessionmaker[Session], claim: Claim, progress: dict[str, Any]) -> bool:
    """Save the last progress of a job that the worker's shutdown stopped and leave it running: the worker's main
    process queues it again once it takes no more messages (`worker.lifecycle`). False if it was cancelled."""
    with sessions() as session:
        held = heartbeat(session, claim, progress) is Standing.HELD
    if held:
        logger.info("job %s: stopped for the worker's shutdown; it goes back to the queue", claim.job_id)
    return held


def _train(
    claim: Claim, files: JobFiles, beat: Heartbeat, sessions: sessionmaker[Session], artifacts_dir: Path
) -> bool:
    """Train into the job's run folder, resuming from its last checkpoint when an earlier start left one; True
    when the stop flag ended it early (its checkpoint written)."""
    problems = request_problems(claim.config)
    if problems:
        raise JobError(problems[0])
    checkpoint = latest_checkpoint(files.run_dir)
    if checkpoint is None and files.run_dir.exists():
        # An earlier start died before its first checkpoint: nothing to keep.
        shutil.rmtree(files.run_dir)
    mapping = dict(claim.config)
    if claim.device_id is not None:
        # The run keeps its own copy of the device, so a resume and the trained user's evaluations find it.
        files.run_dir.mkdir(parents=True, exist_ok=True)
        copied = files.run_dir / "device.zip"
        device_path = copied if copied.exists() else files.run_dir / "device.xml"
        if not device_path.exists():
            device_path = _copy_device(claim.device_id, sessions, artifacts_dir, files.run_dir)
        mapping["task_params"] = {**(mapping.get("task_params") or {}), "device_path": str(device_path)}
    config = from_mapping(RunConfig, mapping)
    # The job names its starting user by reference; only here does it become a folder, checked for ownership.
    start = (
        _user_folder(config.training.init_from, claim.owner_id, sessions, artifacts_dir)
        if config.training.init_from
        else None
    )
    resumed_from = checkpoint[0] if checkpoint is not None else None
    beat.record(steps_done=resumed_from or 0, total_steps=config.training.total_steps, resumed_from_step=resumed_from)
    if config.distillation is not None:
        # A user that sees, taught by the user the job names (a shipped one or one of the owner's).
        teacher = _user_folder(config.distillation.teacher, claim.owner_id, sessions, artifacts_dir)
        taught = distill(config, files.run_dir, resume=checkpoint is not None, hooks=[beat.record_training],
                         stop=beat.stop, teacher_folder=teacher)  # fmt: skip
        beat.record(steps_done=taught.steps_done)
        return taught.stopped
    result = train(
        config,
        files.run_dir,
        resume=checkpoint is not None,
        hooks=[beat.record_training],
        stop=beat.stop,
        init_folder=start,
    )
    beat.record(steps_done=result.steps_done)
    return result.stopped


def _evaluate(
    claim: Claim, files: JobFiles, beat: Heartbeat, sessions: sessionmaker[Session], artifacts_dir: Path
) -> None:
    """Evaluate the named user into the job's results folder, with the job's device preview in its reports."""
    task = claim.config
    user = _user_folder(str(task["user"]), claim.owner_id, sessions, artifacts_dir)
    device_preview = _device_preview(claim.device_id, sessions, artifacts_dir)
    if files.results_dir.exists():
        shutil.rmtree(files.results_dir)
    files.results_dir.mkdir(parents=True)
    variant = task.get("variant")
    task_params: dict[str, Any] = {k: v for k, v in (task.get("task_params") or {}).items() if v is not None}
    placement = task.get("device")
    if placement is not None:
        # The results keep their own copy: the replay and a rerun still work once the upload is deleted.
        device_path = _copy_device(claim.device_id, sessions, artifacts_dir, files.results_dir)
        task_params |= {
            "device_path": str(device_path),
            "device_position_m": placement["position_m"],
            "device_euler_deg": placement["euler_deg"],
        }
        if "target_sites" in placement:
            # Pointing's targets (the API sets its variant to "device" unless the job names another).
            variant = variant or "device"
            task_params["target_sites"] = placement.get("target_sites") or ()
    episodes = int(task["episodes"])
    beat.record(episodes_done=0, total_episodes=episodes)
    started = time.monotonic()

    def record_episode(done: int, total: int) -> None:
        eta = (time.monotonic() - started) / done * (total - done)
        beat.record(episodes_done=done, total_episodes=total, eta_s=round(eta, 1))
        if beat.stop.is_set() and done < total:
            raise _Stopped

    summary = evaluate(
        user,
        files.results_dir,
        episodes=episodes,
        rate_hz=None if task.get("rate_hz") is None else float(task["rate_hz"]),
        variant=variant,
        seed=int(task.get("seed", 0)),
        task_params=task_params,
        device_preview=device_preview,
        progress=record_episode,
        stop=beat.stop,
    )
    # The compiled scene is tens of megabytes and the same for every evaluation of a user on a device: kept once.
    ArtifactStore(artifacts_dir).share(files.result(MODEL))
    beat.record(trials=summary["trials"], success_rate=summary["success_rate"])


def _compare(
    claim: Claim, files: JobFiles, beat: Heartbeat, sessions: sessionmaker[Session], artifacts_dir: Path
) -> None:
    """Compare the study's conditions that succeeded (statistics, report, tidy trials) into its results folder."""
    planned = {entry["job_id"]: entry for entry in claim.config.get("conditions", [])}
    with sessions() as session:
        jobs = [(job.id, job.status, job.error) for job in studies.conditions(session, claim.job_id)]
    ended = []
    for job_id, status, error in jobs:
        entry = planned.get(job_id, {})
        name, parameters = str(entry.get("name", job_id)), dict(entry.get("parameters") or {})
        results = JobFiles.of(artifacts_dir, job_id).results_dir if status == JobStatus.SUCCEEDED else None
        reason = None if results is not None else (error or f"it was {status}")
        ended.append(ConditionResults(name, parameters, results, reason))
    beat.record(conditions_succeeded=sum(c.results_dir is not None for c in ended), conditions=len(ended))
    if files.results_dir.exists():
        shutil.rmtree(files.results_dir)
    seed = int(claim.config.get("seed", 0))
    analysis = compare_conditions(files.results_dir, ended, baseline=claim.config.get("baseline"), seed=seed)
    beat.record(comparisons=len(analysis["comparisons"]), failed_conditions=sorted(analysis["failed_conditions"]))


def _copy_device(device_id: str | None, sessions: sessionmaker[Session], artifacts_dir: Path, folder: Path) -> Path:
    """The job's uploaded device, copied into ``folder`` under its kind's suffix (``device.xml`` or ``device.zip``)."""
    device = None
    if device_id is not None:
        with sessions() as session:
            device = session.get(Device, device_id)
            if device is not None:
                storage_key, filename = device.storage_key, device.filename
    if device is None:
        raise JobError(f"device {device_id} was deleted after the job was submitted; submit the job again")
    suffix = ".zip" if filename.lower().endswith(".zip") else ".xml"
    path = folder / f"device{suffix}"
    shutil.copyfile(ArtifactStore(artifacts_dir).path(storage_key), path)
    return path


def _user_folder(user: str, owner_id: int, sessions: sessionmaker[Session], artifacts_dir: Path) -> Path:
    """The folder of ``shipped:<name>`` or of the owner's succeeded training job with that id."""
    if user.startswith(SHIPPED_PREFIX):
        name = user.removeprefix(SHIPPED_PREFIX)
        available = shipped_users()
        if name not in available:
            listed = ", ".join(available) if available else "none are installed"
            raise JobError(f"no shipped user {name!r}; shipped users: {listed}")
        return SHIPPED_USERS / name
    with sessions() as session:
        source = session.get(Job, user)
        if source is None or source.owner_id != owner_id or source.kind != JobKind.TRAIN:
            raise JobError(f"no training job {user} in this account")
        if source.status != JobStatus.SUCCEEDED:
            raise JobError(f"training job {user} is {source.status}, not succeeded")
    return JobFiles.of(artifacts_dir, user).run_dir


def _device_preview(device_id: str | None, sessions: sessionmaker[Session], artifacts_dir: Path) -> Path | None:
    """The stored preview of the job's device, if it has a device that still exists and has a preview."""
    if device_id is None:
        return None
    with sessions() as session:
        device = session.get(Device, device_id)
        if device is None:
            return None
        storage_key = device.storage_key
    path = ArtifactStore(artifacts_dir).beside(storage_key, PREVIEW_SUFFIX)
    return path if path.is_file() else None
