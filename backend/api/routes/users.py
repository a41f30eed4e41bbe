"""``/api/v1/me`` and ``/api/v1/trained-users``: who the token belongs to, and the users an evaluation can use."""

from __future__ import annotations

from fastapi import APIRouter

from backend.api.deps import CurrentUser, SessionDep
from backend.schemas import MeOut, TrainedUserOut
from backend.services import trained_users

router = APIRouter(tags=["users"])


@router.get("/me")
def get_me(user: CurrentUser) -> MeOut:
    """The user of the bearer token: a cheap way for a client to check a token."""
    return MeOut.model_validate(user)


@router.get("/trained-users")
def list_trained_users(session: SessionDep, user: CurrentUser) -> list[TrainedUserOut]:
    """The shipped users, then your succeeded training jobs (newest first): what an evaluation's task.user takes."""
    found = trained_users.trained_users(session, user.id, trained_users.shipped_users_dir())
    return [TrainedUserOut.model_validate(trained) for trained in found]
