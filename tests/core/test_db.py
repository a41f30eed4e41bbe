"""The database: migrations that match the models, and SQLite set up for a reader beside a writer."""

from __future__ import annotations

from pathlib import Path

from alembic import command
from sqlalchemy import text

from core.db import MIGRATIONS_DIR, alembic_config, create_db_engine, upgrade_database
from core.settings import Settings


def test_migrations_match_the_models(settings: Settings) -> None:
    upgrade_database(settings)
    command.check(alembic_config(settings))


def test_new_revisions_have_their_template_beside_the_migrations() -> None:
    # Package data: `alembic revision` renders new revision files from it.
    assert (MIGRATIONS_DIR / "script.py.mako").is_file()


def test_sqlite_runs_in_wal_mode_with_foreign_keys(tmp_path: Path) -> None:
    engine = create_db_engine(Settings(simuser_data_dir=tmp_path / "data"))
    with engine.connect() as connection:
        journal_mode = connection.execute(text("PRAGMA journal_mode")).scalar()
        foreign_keys = connection.execute(text("PRAGMA foreign_keys")).scalar()
    engine.dispose()
    assert (journal_mode, foreign_keys) == ("wal", 1)
