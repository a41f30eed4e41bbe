"""Trained users an evaluation can use: those shipped with simuser and the owner's succeeded training jobs.

Shipped users are found as folders of ``sim/users`` holding a ``config.toml``, located without importing
``sim`` (its evaluation module loads torch).
"""

from __future__ import annotations

import importlib.util
import re
import tomllib
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any, Literal

from sqlalchemy import select
from sqlalchemy.orm import Session

from core.models import Job, JobKind, JobStatus

#: How an evaluation task names a shipped user: ``shipped:<folder name>``.
SHIPPED_PREFIX = "shipped:"
#: A shipped user's folder name: never a path.
SHIPPED_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
#: The file that makes a folder of ``sim/users`` a shipped user.
SHIPPED_CONFIG = "config.toml"
#: The user evaluations take when the designer trained none; listed first.
DEFAULT_SHIPPED_USER = "pointing"


@dataclass(frozen=True)
class TrainedUser:
    """A user to evaluate; ``id`` is what an evaluation's ``task.user`` takes."""

    id: str
    name: str
    source: Literal["shipped", "training"]
    config: dict[str, Any]
    created_at: datetime | None

    @property
    def perception(self) -> Literal["vision", "privileged"]:
        """``vision``: it finds its target through the eye alone; ``privileged``: it reads the target's coordinates
        (as ``sim.config.perception_record`` tells them apart, from the config as stored)."""
        perception = self.config.get("perception") or {}
        return "vision" if perception.get("vision") is not None and perception.get("target") is False else "privileged"


def shipped_users_dir() -> Path:
    """``sim/users`` of the installed ``sim`` package (found by its import spec, so ``sim`` is not imported)."""
    spec = importlib.util.find_spec("sim")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError("the sim package is not installed")
    return Path(next(iter(spec.submodule_search_locations))) / "users"


def shipped_users(folder: Path) -> list[TrainedUser]:
    """The shipped users in ``folder``, the default one first and then by name, each with the run
    config it was trained with."""
    if not folder.is_dir():
        return []
    users = []
    names = sorted((path.name for path in folder.iterdir()), key=lambda name: (name != DEFAULT_SHIPPED_USER, name))
    for name in names:
        if (user := shipped_user(folder, name)) is not None:
            users.append(user)
    return users


def shipped_user(folder: Path, name: str) -> TrainedUser | None:
    """The shipped user ``name`` (a folder of ``folder``, as the API's ``shipped:<name>`` pattern
    allows), or None if none is shipped so."""
    path = folder / name / SHIPPED_CONFIG
    if not path.is_file():
        return None
    with path.open("rb") as file:
        config = tomllib.load(file)
    return TrainedUser(f"{SHIPPED_PREFIX}{name}", name, "shipped", config, None)


def trained_users(session: Session, owner_id: int, shipped_dir: Path) -> list[TrainedUser]:
    """The shipped users, then the owner's succeeded training jobs, newest first."""
    succeeded = select(Job).where(
        (Job.owner_id == owner_id) & (Job.kind == JobKind.TRAIN.value) & (Job.status == JobStatus.SUCCEEDED.value)
    )
    jobs = session.scalars(succeeded.order_by(Job.created_at.desc(), Job.id.desc())).all()
    trained = [
        TrainedUser(job.id, f"training {job.id[:8]}", "training", dict(job.config), job.created_at) for job in jobs
    ]
    return [*shipped_users(shipped_dir), *trained]
