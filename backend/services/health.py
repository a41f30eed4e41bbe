"""Whether the server can do its work: its database answers, and a worker is alive to run jobs."""

from __future__ import annotations

from pathlib import Path

from sqlalchemy import text
from sqlalchemy.exc import SQLAlchemyError
from sqlalchemy.orm import Session

from core.liveness import alive_workers, liveness_dir, worker_beats


class DatabaseUnavailable(RuntimeError):
    """The database does not answer."""


class NoWorkerAlive(RuntimeError):
    """No worker has shown a sign of life lately: queued jobs wait. The message says since when."""


def check_database(session: Session) -> None:
    """Run a trivial query; raises `DatabaseUnavailable` naming the kind of failure."""
    try:
        session.execute(text("SELECT 1"))
    except SQLAlchemyError as error:
        raise DatabaseUnavailable(f"the database does not answer ({type(error).__name__})") from None


def check_workers(artifacts_dir: Path, down_after_s: float) -> int:
    """How many workers were alive within ``down_after_s``; raises `NoWorkerAlive` when none was."""
    folder = liveness_dir(artifacts_dir)
    alive = len(alive_workers(folder, down_after_s))
    if alive:
        return alive
    beats = worker_beats(folder)
    last = f"the last, {beats[0].node}, {beats[0].age_s:.0f} s ago" if beats else "none is running"
    raise NoWorkerAlive(f"no worker has been alive for {down_after_s:g} s ({last}); queued jobs wait")
