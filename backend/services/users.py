"""Users and their API tokens."""

from __future__ import annotations

import re
from dataclasses import dataclass

from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from backend.auth import new_token, token_record
from core.models import User

_USER_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


class InvalidUserName(ValueError):
    """The name does not fit the rules for user names."""


class UserNameTaken(ValueError):
    """Another user has that name already."""


@dataclass(frozen=True)
class NewUser:
    """A user just created, with the one copy of their token that will ever be shown."""

    user: User
    token: str


def create_user(session: Session, name: str) -> NewUser:
    """Create the user ``name`` with a first API token, and commit."""
    if not _USER_NAME.fullmatch(name):
        raise InvalidUserName(
            f"invalid user name {name!r}: use 1 to 64 letters, digits, '.', '_' or '-', starting with a letter or digit"
        )
    user = User(name=name)
    session.add(user)
    try:
        session.flush()
    except IntegrityError:
        session.rollback()
        raise UserNameTaken(f"a user named {name!r} already exists; pick another name") from None
    token = new_token()
    session.add(token_record(user, token))
    session.commit()
    return NewUser(user=user, token=token)
