"""Alembic migrations of the simuser database; run them with `core.db.upgrade_database`."""
