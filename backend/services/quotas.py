"""Per-user quotas: how much of the platform one user may hold at once, so that nobody's flood delays another.

Checked when work is submitted (a job, an upload), never while it runs: a job already accepted finishes.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from core.job_files import JobFiles
from core.models import Device, Job, JobKind, JobStatus
from core.settings import Settings

GIBIBYTE = 1024**3


class QuotaExceeded(RuntimeError):
    """The request would take the user past one of their quotas; the message names it and how to get room."""


@dataclass(frozen=True)
class Quotas:
    """A user's limits (see `Settings` for what each means)."""

    active_jobs: int
    episodes_per_job: int
    training_steps_per_job: int
    storage_bytes: int

    @classmethod
    def from_settings(cls, settings: Settings) -> Quotas:
        return cls(
            active_jobs=settings.quota_active_jobs,
            episodes_per_job=settings.quota_episodes_per_job,
            training_steps_per_job=settings.quota_training_steps_per_job,
            storage_bytes=settings.quota_storage_bytes,
        )


def _tree_bytes(folder: Path, seen: set[tuple[int, int]]) -> int:
    """Bytes of the files under ``folder`` (0 if there is none) not in ``seen`` (device and inode), which
    gains them: a file shared by hard links counts once. Links are not followed."""
    total = 0
    for root, _dirs, files in os.walk(folder):
        for name in files:
            try:
                status = os.lstat(os.path.join(root, name))
            except FileNotFoundError:
                continue  # removed while we counted
            if (status.st_dev, status.st_ino) not in seen:
                seen.add((status.st_dev, status.st_ino))
                total += status.st_size
    return total


def storage_bytes(session: Session, artifacts_dir: Path, owner_id: int) -> int:
    """What ``owner_id`` stores: their uploads and every file their jobs wrote."""
    uploads = session.scalar(select(func.coalesce(func.sum(Device.size_bytes), 0)).where(Device.owner_id == owner_id))
    job_ids = session.scalars(select(Job.id).where(Job.owner_id == owner_id)).all()
    seen: set[tuple[int, int]] = set()
    return int(uploads or 0) + sum(_tree_bytes(JobFiles.of(artifacts_dir, job_id).root, seen) for job_id in job_ids)


def _size(size_bytes: int) -> str:
    """Bytes in GiB, or in MiB below one GiB."""
    return f"{size_bytes / GIBIBYTE:.2f} GiB" if size_bytes >= GIBIBYTE else f"{size_bytes / 2**20:.1f} MiB"


def check_storage(session: Session, artifacts_dir: Path, owner_id: int, quotas: Quotas) -> None:
    """`QuotaExceeded` when the user's stored files have reached their storage quota."""
    used = storage_bytes(session, artifacts_dir, owner_id)
    if used >= quotas.storage_bytes:
        raise QuotaExceeded(
            f"storage quota reached: your devices and job results take {_size(used)} of {_size(quotas.storage_bytes)}; "
            "delete devices you no longer need, or ask the operator to raise QUOTA_STORAGE_BYTES"
        )


def check_job(
    session: Session,
    artifacts_dir: Path,
    owner_id: int,
    quotas: Quotas,
    *,
    kind: JobKind,
    episodes: int = 0,
    training_steps: int = 0,
) -> None:
    """`QuotaExceeded` when a new job of ``kind`` would pass one of the user's quotas."""
    if kind in (JobKind.EVALUATE, JobKind.STUDY) and episodes > quotas.episodes_per_job:
        raise QuotaExceeded(f"episodes quota: at most {quotas.episodes_per_job:,} episodes a job, not {episodes:,}")
    if kind == JobKind.TRAIN and training_steps > quotas.training_steps_per_job:
        raise QuotaExceeded(
            f"training quota: at most {quotas.training_steps_per_job:,} steps a job (training.total_steps), "
            f"not {training_steps:,}"
        )
    active = session.scalar(
        select(func.count())
        .select_from(Job)
        .where(
            (Job.owner_id == owner_id)
            & ((Job.status == JobStatus.QUEUED.value) | (Job.status == JobStatus.RUNNING.value))
            # A study counts once, as the one submission it is: its conditions are its parts.
            & Job.parent_id.is_(None)
        )
    )
    if (active or 0) >= quotas.active_jobs:
        raise QuotaExceeded(
            f"job quota: you have {active} queued or running jobs, the most at once is {quotas.active_jobs}; "
            "wait for one to finish or cancel one"
        )
    check_storage(session, artifacts_dir, owner_id, quotas)
