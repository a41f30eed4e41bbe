"""API tokens: made with `secrets`, stored only as SHA-256, looked up by that hash."""

from __future__ import annotations

import hashlib
import secrets

from sqlalchemy import select
from sqlalchemy.orm import Session

from core.models import ApiToken, User

#: Characters of a token kept in clear, so that a user can tell their tokens apart.
TOKEN_PREFIX_LENGTH = 8


def new_token() -> str:
    """A fresh bearer token (256 random bits, URL-safe)."""
    return secrets.token_urlsafe(32)


def hash_token(token: str) -> str:
    """The SHA-256 hex digest under which ``token`` is stored."""
    return hashlib.sha256(token.encode()).hexdigest()


def token_record(user: User, token: str) -> ApiToken:
    """The row that lets ``token`` authenticate ``user``; the token itself is not kept."""
    return ApiToken(user_id=user.id, token_hash=hash_token(token), prefix=token[:TOKEN_PREFIX_LENGTH])


def user_for_token(session: Session, token: str) -> User | None:
    """The owner of ``token``, or None when no user has it."""
    statement = select(User).join(ApiToken, ApiToken.user_id == User.id).where(ApiToken.token_hash == hash_token(token))
    return session.scalars(statement).one_or_none()
