"""The FastAPI application, built from settings by `create_app` (nothing is connected at import time)."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from fastapi.exceptions import RequestValidationError

from backend.api.deps import AppContext
from backend.api.errors import validation_error
from backend.api.limits import MULTIPART_OVERHEAD_BYTES, BodyLimit, BodySizeLimit
from backend.api.router import API_PREFIX, api_router
from backend.api.routes import health, replay
from backend.services.devices import upload_limit_message
from backend.services.replay import ReplayManager
from backend.services.tasks import TaskCatalog
from backend.web import WEB_DIR, WebFiles
from core.db import create_db_engine, create_session_factory
from core.queue import JobQueue
from core.settings import Settings
from core.storage import ArtifactStore


def create_app(settings: Settings) -> FastAPI:
    """The simuser API for ``settings``: its own engine, sessions, artifact store and job queue; OpenAPI at
    /openapi.json."""
    engine = create_db_engine(settings)
    queue = JobQueue.from_settings(settings)
    context = AppContext(
        settings=settings,
        engine=engine,
        session_factory=create_session_factory(engine),
        store=ArtifactStore(settings.artifacts_dir),
        tasks=TaskCatalog(settings.task_describe_timeout_s),
    )
    replays = ReplayManager.from_settings(settings)

    @asynccontextmanager
    async def lifespan(_app: FastAPI) -> AsyncIterator[None]:
        yield
        await replays.close_all()
        queue.close()
        engine.dispose()

    app = FastAPI(
        title="simuser",
        summary="Evaluate physical interfaces with a simulated, muscle-driven user.",
        openapi_url="/openapi.json",
        lifespan=lifespan,
    )
    app.add_exception_handler(RequestValidationError, validation_error)
    app.state.context = context
    app.state.queue = queue
    app.state.replays = replays
    app.add_middleware(
        BodySizeLimit,
        upload=BodyLimit(
            settings.max_upload_bytes + MULTIPART_OVERHEAD_BYTES, upload_limit_message(settings.max_upload_bytes)
        ),
        other=BodyLimit(
            settings.max_json_body_bytes,
            f"the request body is over the limit of {settings.max_json_body_bytes:,} bytes (MAX_JSON_BODY_BYTES)",
        ),
        upload_paths=frozenset({f"{API_PREFIX}/devices"}),
    )
    app.include_router(health.router)
    app.include_router(api_router)
    app.include_router(replay.proxy_router)
    # Keep it last: a mount at / answers every path, so routes and mounts added after it would never be reached.
    if WEB_DIR.is_dir():
        app.mount("/", WebFiles(directory=WEB_DIR, html=True), name="web")
    return app
