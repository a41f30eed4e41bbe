"""Ownership, the no-paths rule and the quotas at the service layer, on a real database (SQLite and PostgreSQL),
without HTTP.

A job names every resource by id (devices by device id, starting users as ``shipped:<name>`` or a training
job's id) and may use only its owner's; another user's answers as missing, and no message holds a server path.
"""

from __future__ import annotations

import dataclasses
import math
import uuid
from dataclasses import dataclass
from typing import Any

import pytest
from celery import Celery
from sqlalchemy.orm import Session

from backend.schemas import DevicePlacementIn, EvaluateTaskIn
from backend.services.jobs import JobRejected, Limits, submit_evaluate_job, submit_train_job
from backend.services.quotas import QuotaExceeded, Quotas, check_job, storage_bytes
from backend.services.tasks import TaskCatalog
from backend.services.trained_users import trained_users
from backend.services.users import create_user
from core.job_config import request_problems
from core.job_files import JobFiles
from core.models import Device, Job, JobKind, JobStatus
from core.queue import JobQueue
from core.settings import Settings
from core.storage import ArtifactStore
from tests.backend.conftest import REPO_ROOT

#: A queue no rejected job reaches; a job that got through would fail on it.
UNUSED_QUEUE = JobQueue(Celery("unused", broker="memory://"))
#: The tasks as the API learns them (``python -m sim.tasks``), asked once for this module.
TASKS = TaskCatalog(timeout_s=60)


@pytest.fixture
def owners(session: Session) -> dict[str, Any]:
    """Alice with a succeeded training job and a device; bob with nothing."""
    # The PostgreSQL database lives for the whole test session: names of this test only.
    tag = uuid.uuid4().hex[:8]
    alice, bob = create_user(session, f"alice-{tag}").user, create_user(session, f"bob-{tag}").user
    trained = Job(owner_id=alice.id, kind=JobKind.TRAIN.value, status=JobStatus.SUCCEEDED.value, config={})
    device = Device(
        owner_id=alice.id,
        name="panel",
        filename="panel.xml",
        storage_key=f"devices/{uuid.uuid4().hex}.xml",
        summary={"sites": ["target_a"]},
        size_bytes=100,
    )
    session.add_all([trained, device])
    session.commit()
    return {"alice": alice.id, "bob": bob.id, "trained": trained.id, "device": device.id}


@dataclass
class Submit:
    """The job services on this test's database, with the default quotas."""

    session: Session
    limits: Limits

    def train(self, owner_id: int, task: dict[str, Any]) -> Job:
        return submit_train_job(self.session, UNUSED_QUEUE, self.limits, owner_id=owner_id, task=task)

    def evaluate(self, owner_id: int, task: EvaluateTaskIn) -> Job:
        return submit_evaluate_job(self.session, UNUSED_QUEUE, self.limits, TASKS, owner_id=owner_id, task=task)


@pytest.fixture
def submit(session: Session, settings: Settings) -> Submit:
    return Submit(session, Limits.from_settings(settings))


def test_another_users_training_job_is_no_starting_point(submit: Submit, owners: dict[str, Any]) -> None:
    with pytest.raises(JobRejected, match=f"^no training job {owners['trained']} in your account$"):
        submit.train(owners["bob"], {"training": {"init_from": owners["trained"]}})


def test_another_users_trained_user_cannot_be_evaluated_or_listed(submit: Submit, owners: dict[str, Any]) -> None:
    task = EvaluateTaskIn(user=owners["trained"])
    with pytest.raises(JobRejected, match=f"^no training job {owners['trained']} in your account$"):
        submit.evaluate(owners["bob"], task)
    listed = [user.id for user in trained_users(submit.session, owners["bob"], REPO_ROOT / "sim" / "users")]
    assert owners["trained"] not in listed and "shipped:pointing" in listed


def test_another_users_device_is_refused(submit: Submit, owners: dict[str, Any]) -> None:
    task = EvaluateTaskIn(user="shipped:pointing", device=DevicePlacementIn(id=owners["device"]))
    with pytest.raises(JobRejected, match=f"^no device {owners['device']} in your account"):
        submit.evaluate(owners["bob"], task)


@pytest.mark.parametrize(
    ("task", "named"),
    [
        (
            {"task_params": {"device_path": "/srv/data/artifacts/jobs/x/results/device.xml"}},
            "task.task_params.device_path",
        ),
        (
            {"curriculum": [{"step": 0, "task_params": {"device_path": "/etc/passwd"}}]},
            "task.curriculum[0].task_params",
        ),
        ({"training": {"run_dir": "/tmp"}}, "task.training.run_dir"),
    ],
)
def test_a_path_field_is_refused_without_echoing_the_path(
    submit: Submit, owners: dict[str, Any], task: dict[str, Any], named: str
) -> None:
    with pytest.raises(JobRejected) as refused:
        submit.train(owners["bob"], task)
    message = str(refused.value)
    assert named in message and "the API takes no server paths" in message
    assert "/srv" not in message and "/etc" not in message and "/tmp" not in message


@pytest.mark.parametrize("init_from", ["/srv/data/artifacts/jobs/x/run", "runs/drive3", "pointing", "../pointing"])
def test_a_starting_user_named_by_folder_is_refused(submit: Submit, owners: dict[str, Any], init_from: str) -> None:
    with pytest.raises(JobRejected, match=r"name a shipped user as 'shipped:<name>' or one of your succeeded"):
        submit.train(owners["alice"], {"training": {"init_from": init_from}})


@pytest.mark.parametrize("user", ["shipped:nobody", "shipped:../pointing"])
def test_an_unknown_shipped_user_is_refused_with_the_shipped_ones(
    submit: Submit, owners: dict[str, Any], user: str
) -> None:
    with pytest.raises(
        JobRejected, match=r"^training.init_from: no shipped user .*; shipped users: shipped:pointing, "
    ):
        submit.train(owners["alice"], {"training": {"init_from": user}})


def test_an_unknown_shipped_user_is_not_evaluated(submit: Submit, owners: dict[str, Any]) -> None:
    task = EvaluateTaskIn(user="shipped:nobody")
    with pytest.raises(JobRejected, match=r"^task.user: no shipped user 'nobody'; shipped users: shipped:pointing, "):
        submit.evaluate(owners["alice"], task)


def test_a_training_not_yet_succeeded_is_no_starting_point(submit: Submit, owners: dict[str, Any]) -> None:
    running = Job(owner_id=owners["alice"], kind=JobKind.TRAIN.value, status=JobStatus.RUNNING.value, config={})
    submit.session.add(running)
    submit.session.commit()
    with pytest.raises(JobRejected, match=f"^training job {running.id} is running; use it once it has succeeded$"):
        submit.train(owners["alice"], {"training": {"init_from": running.id}})


def test_numbers_that_are_not_finite_are_named() -> None:
    task = {"ppo": {"learning_rate": math.nan}, "curriculum": [{"step": 0, "task_params": {"dwell_time_s": math.inf}}]}
    assert request_problems(task) == [
        "task.ppo.learning_rate must be a finite number, not nan",
        "task.curriculum[0].task_params.dwell_time_s must be a finite number, not inf",
    ]
    assert request_problems({"ppo": {"learning_rate": 1e-4}, "task": "pointing", "tags": [1, 2.5]}) == []


def test_quotas_bound_a_users_jobs_episodes_steps_and_storage(
    submit: Submit, owners: dict[str, Any], settings: Settings
) -> None:
    small = Quotas(active_jobs=2, episodes_per_job=50, training_steps_per_job=10_000, storage_bytes=2**20)
    session, artifacts = submit.session, settings.artifacts_dir
    for _ in range(2):
        submit.session.add(Job(owner_id=owners["bob"], kind=JobKind.EVALUATE.value, config={}))
    submit.session.commit()
    with pytest.raises(QuotaExceeded, match=r"^job quota: you have 2 queued or running jobs, the most at once is 2;"):
        check_job(session, artifacts, owners["bob"], small, kind=JobKind.EVALUATE, episodes=10)
    # Alice's own count is hers: bob's queue does not limit her.
    check_job(session, artifacts, owners["alice"], small, kind=JobKind.EVALUATE, episodes=10)
    with pytest.raises(QuotaExceeded, match=r"^episodes quota: at most 50 episodes a job, not 51$"):
        check_job(session, artifacts, owners["alice"], small, kind=JobKind.EVALUATE, episodes=51)
    with pytest.raises(QuotaExceeded, match=r"^training quota: at most 10,000 steps a job .*not 10,001$"):
        check_job(session, artifacts, owners["alice"], small, kind=JobKind.TRAIN, training_steps=10_001)
    results = artifacts / "jobs" / owners["trained"] / "results"
    results.mkdir(parents=True)
    (results / "model.mjb").write_bytes(b"x" * (2**20 - 100))
    assert storage_bytes(session, artifacts, owners["alice"]) == 2**20  # with the 100-byte device
    with pytest.raises(
        QuotaExceeded, match=r"^storage quota reached: your devices and job results take 1.0 MiB of 1.0 MiB;"
    ):
        check_job(
            session,
            artifacts,
            owners["alice"],
            dataclasses.replace(small, storage_bytes=2**20),
            kind=JobKind.EVALUATE,
            episodes=1,
        )


def test_a_file_shared_between_jobs_counts_once(submit: Submit, owners: dict[str, Any], settings: Settings) -> None:
    store = ArtifactStore(settings.artifacts_dir)
    jobs = [Job(owner_id=owners["bob"], kind=JobKind.EVALUATE.value, config={}) for _ in range(3)]
    submit.session.add_all(jobs)
    submit.session.commit()
    for job in jobs:
        model = JobFiles.of(settings.artifacts_dir, job.id).result("model.mjb")
        model.parent.mkdir(parents=True)
        model.write_bytes(b"m" * 5000)
        store.share(model)
    assert storage_bytes(submit.session, settings.artifacts_dir, owners["bob"]) == 5000


@pytest.mark.parametrize("steps", [0, -5])
def test_a_training_job_that_trains_nothing_is_refused(submit: Submit, owners: dict[str, Any], steps: int) -> None:
    with pytest.raises(JobRejected, match="total_steps"):
        submit.train(owners["alice"], {"training": {"total_steps": steps}})
