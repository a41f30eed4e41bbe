"""Whether the server can do its work."""

from __future__ import annotations

from sqlalchemy import text
from sqlalchemy.exc import SQLAlchemyError
from sqlalchemy.orm import Session


class DatabaseUnavailable(RuntimeError):
    """The database does not answer."""


def check_database(session: Session) -> None:
    """Run a trivial query; raises `DatabaseUnavailable` naming the kind of failure."""
    try:
        session.execute(text("SELECT 1"))
    except SQLAlchemyError as error:
        raise DatabaseUnavailable(f"the database does not answer ({type(error).__name__})") from None
