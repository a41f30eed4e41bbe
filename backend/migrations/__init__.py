"""Alembic migrations of the simuser database; run them with `backend.db.upgrade_database`."""
