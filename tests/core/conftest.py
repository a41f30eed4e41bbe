"""Fixtures: each test on SQLite, then on a PostgreSQL database made for the test session; settings and a
session on the migrated database."""

from __future__ import annotations

import socket
import uuid
from collections.abc import Iterator
from pathlib import Path

import psycopg
import pytest
from psycopg import sql
from sqlalchemy.orm import Session

from core.db import create_db_engine, create_session_factory, upgrade_database
from core.settings import Settings

POSTGRES_HOST, POSTGRES_PORT, POSTGRES_DATABASE = "127.0.0.1", 5432, "test"


def _connect_postgres_admin() -> tuple[psycopg.Connection, str]:
    """A connection to the shared ``test`` database as the first role that gets in, and that role.

    Skips (the reason shows in pytest's -ra summary) only when nothing listens on the port; a server that
    refuses both roles is a failure.
    """
    try:
        socket.create_connection((POSTGRES_HOST, POSTGRES_PORT), timeout=5).close()
    except OSError as error:
        pytest.skip(f"PostgreSQL at {POSTGRES_HOST}:{POSTGRES_PORT} is unreachable ({error})")
    errors = []
    for role in ("root", "postgres"):
        try:
            connection = psycopg.connect(
                host=POSTGRES_HOST,
                port=POSTGRES_PORT,
                user=role,
                dbname=POSTGRES_DATABASE,
                autocommit=True,
                connect_timeout=5,
            )
        except psycopg.OperationalError as error:
            errors.append(f"{role}: {str(error).strip().splitlines()[0]}")
        else:
            return connection, role
    pytest.fail(f"PostgreSQL at {POSTGRES_HOST}:{POSTGRES_PORT} let no role in: {'; '.join(errors)}")


@pytest.fixture(scope="session", params=["sqlite", "postgresql"])
def database_url(request: pytest.FixtureRequest) -> Iterator[str | None]:
    """None for the default (SQLite in the data dir), or a PostgreSQL database made for this test session."""
    if request.param == "sqlite":
        yield None
        return
    admin, role = _connect_postgres_admin()
    name = f"simuser_test_{uuid.uuid4().hex[:12]}"
    admin.execute(sql.SQL("CREATE DATABASE {}").format(sql.Identifier(name)))
    try:
        yield f"postgresql+psycopg://{role}@{POSTGRES_HOST}:{POSTGRES_PORT}/{name}"
    finally:
        admin.execute(sql.SQL("DROP DATABASE IF EXISTS {} WITH (FORCE)").format(sql.Identifier(name)))
        admin.close()


@pytest.fixture
def settings(database_url: str | None, tmp_path: Path) -> Settings:
    """Settings for a data dir of this test and the session's database (SQLite, then PostgreSQL)."""
    return Settings(simuser_data_dir=tmp_path / "data", database_url=database_url or "")


@pytest.fixture
def session(settings: Settings) -> Iterator[Session]:
    """A database session on the migrated database of ``settings``."""
    upgrade_database(settings)
    engine = create_db_engine(settings)
    with create_session_factory(engine)() as session:
        yield session
    engine.dispose()
