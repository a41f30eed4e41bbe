"""Request dependencies, as `Annotated` aliases: the app's context, a database session, the job queue, the tasks'
descriptions and the current user."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Annotated, cast

from fastapi import Depends, HTTPException, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from backend.auth import user_for_token
from backend.services.tasks import TaskCatalog
from core.models import User
from core.queue import JobQueue
from core.settings import Settings
from core.storage import ArtifactStore

#: Appended to every 401, so that a client learns how to get in.
TOKEN_HINT = "send 'Authorization: Bearer <token>'; create a user and token with `python -m backend users create NAME`"


@dataclass(frozen=True)
class AppContext:
    """What `backend.app.create_app` builds once per app and every request shares."""

    settings: Settings
    engine: Engine
    session_factory: sessionmaker[Session]
    store: ArtifactStore
    tasks: TaskCatalog


def get_context(request: Request) -> AppContext:
    """The context of the app serving ``request``."""
    return cast(AppContext, request.app.state.context)


ContextDep = Annotated[AppContext, Depends(get_context)]


def get_settings(context: ContextDep) -> Settings:
    """The app's settings."""
    return context.settings


def get_store(context: ContextDep) -> ArtifactStore:
    """The app's artifact store."""
    return context.store


def get_tasks(context: ContextDep) -> TaskCatalog:
    """The app's descriptions of the tasks (asked for on first use)."""
    return context.tasks


def get_session(context: ContextDep) -> Iterator[Session]:
    """A database session for one request, closed (and rolled back if uncommitted) afterwards."""
    with context.session_factory() as session:
        yield session


def get_queue(request: Request) -> JobQueue:
    """The app's job queue."""
    return cast(JobQueue, request.app.state.queue)


SettingsDep = Annotated[Settings, Depends(get_settings)]
StoreDep = Annotated[ArtifactStore, Depends(get_store)]
SessionDep = Annotated[Session, Depends(get_session)]
TasksDep = Annotated[TaskCatalog, Depends(get_tasks)]
QueueDep = Annotated[JobQueue, Depends(get_queue)]

_bearer = HTTPBearer(auto_error=False, description="An API token from `python -m backend users create NAME`.")


def get_current_user(
    session: SessionDep, credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]
) -> User:
    """The user whose bearer token came with the request; 401 when there is none or it is unknown."""
    if credentials is None:
        reason = "not authenticated"
    else:
        user = user_for_token(session, credentials.credentials)
        if user is not None:
            return user
        reason = "invalid or revoked token"
    raise HTTPException(
        status_code=status.HTTP_401_UNAUTHORIZED,
        detail=f"{reason}: {TOKEN_HINT}",
        headers={"WWW-Authenticate": "Bearer"},
    )


CurrentUser = Annotated[User, Depends(get_current_user)]
