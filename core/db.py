"""Database engine, sessions and migrations, each built from `Settings` on demand (nothing at import time)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from alembic import command
from alembic.config import Config
from sqlalchemy import Engine, create_engine, event, make_url
from sqlalchemy.orm import Session, sessionmaker

from core.settings import Settings

MIGRATIONS_DIR = Path(__file__).parent / "migrations"


def create_db_engine(settings: Settings) -> Engine:
    """An engine for ``settings.database_url``: SQLite in WAL mode with foreign keys enforced, or PostgreSQL."""
    url = make_url(settings.database_url)
    if url.get_backend_name() != "sqlite":
        return create_engine(url, pool_pre_ping=True)
    if url.database:
        Path(url.database).parent.mkdir(parents=True, exist_ok=True)
    engine = create_engine(url)
    event.listen(engine, "connect", _enable_sqlite_wal_and_foreign_keys)
    return engine


def _enable_sqlite_wal_and_foreign_keys(dbapi_connection: Any, _connection_record: Any) -> None:
    # WAL lets the API read while a worker writes; SQLite ignores foreign keys unless asked per connection.
    cursor = dbapi_connection.cursor()
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.close()


def create_session_factory(engine: Engine) -> sessionmaker[Session]:
    """Sessions whose objects stay readable after commit, so that services can return what they saved."""
    return sessionmaker(bind=engine, expire_on_commit=False)


def alembic_config(settings: Settings) -> Config:
    """Alembic's configuration built in code; ``migrations/env.py`` takes the database from ``settings``."""
    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS_DIR))
    # Revision files must be importable module names (mypy checks them as part of the package).
    config.set_main_option("file_template", "v%%(rev)s_%%(slug)s")
    config.attributes["settings"] = settings
    return config


def upgrade_database(settings: Settings) -> None:
    """Bring the database to the newest schema (``alembic upgrade head``); a no-op when it is there already."""
    command.upgrade(alembic_config(settings), "head")
