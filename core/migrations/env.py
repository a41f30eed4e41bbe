"""Alembic environment: migrate the database named by the settings (passed in by `core.db.alembic_config`)."""

from typing import Any, Literal

from alembic import context
from alembic.autogenerate.api import AutogenContext

from core.db import create_db_engine
from core.models import Base, UTCDateTime
from core.settings import Settings, load_settings


def _render_item(type_: str, item: Any, autogen_context: AutogenContext) -> str | Literal[False]:
    """Write `UTCDateTime` columns as plain timestamps, so that revisions never import the models."""
    if type_ == "type" and isinstance(item, UTCDateTime):
        return "sa.DateTime(timezone=True)"
    return False


settings: Settings = context.config.attributes.get("settings") or load_settings()
engine = create_db_engine(settings)
try:
    with engine.connect() as connection:
        context.configure(
            connection=connection,
            target_metadata=Base.metadata,
            # SQLite cannot ALTER most constraints; batch mode rebuilds the table instead.
            render_as_batch=connection.dialect.name == "sqlite",
            render_item=_render_item,
        )
        with context.begin_transaction():
            context.run_migrations()
finally:
    engine.dispose()
