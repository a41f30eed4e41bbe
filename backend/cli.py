"""``python -m backend``: run the server, manage users, migrate the database."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from sqlalchemy.exc import OperationalError

from backend.services.users import InvalidUserName, UserNameTaken, create_user
from core.db import create_db_engine, create_session_factory, upgrade_database
from core.settings import Settings, SettingsError, load_settings

#: The address `serve` listens on; expose it through a reverse proxy, not directly.


def _serve(settings: Settings, _args: argparse.Namespace) -> None:
    # Imported here so that user management does not load the web server.
    import uvicorn

    from backend.app import create_app

    upgrade_database(settings)
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port)


def _create_user(settings: Settings, args: argparse.Namespace) -> None:
    upgrade_database(settings)
    engine = create_db_engine(settings)
    try:
        with create_session_factory(engine)() as session:
            new_user = create_user(session, args.name)
    finally:
        engine.dispose()
    print(f"created user {new_user.user.name!r} (id {new_user.user.id}); their API token, shown only now:")
    print(new_user.token)


def _upgrade(settings: Settings, _args: argparse.Namespace) -> None:
    upgrade_database(settings)
    print("database schema is up to date")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="simuser",
        description="simuser server. Settings come from the environment: SIMUSER_DATA_DIR, DATABASE_URL, PORT, ...",
    )
    commands = parser.add_subparsers(required=True, metavar="COMMAND")
    serve = commands.add_parser("serve", help="run the API on $HOST:$PORT (127.0.0.1:8000); migrates the database")
    serve.set_defaults(run=_serve)
    users = commands.add_parser("users", help="manage users").add_subparsers(required=True, metavar="ACTION")
    create = users.add_parser("create", help="create a user; prints their API token on the last line")
    create.add_argument("name")
    create.set_defaults(run=_create_user)
    db = commands.add_parser("db", help="manage the database").add_subparsers(required=True, metavar="ACTION")
    db.add_parser("upgrade", help="migrate the database to the newest schema").set_defaults(run=_upgrade)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; errors are one line on stderr and exit status 1."""
    args = _parser().parse_args(argv)
    try:
        args.run(load_settings(), args)
    except (SettingsError, InvalidUserName, UserNameTaken) as error:
        print(f"simuser: error: {error}", file=sys.stderr)
        return 1
    except OperationalError as error:
        reason = str(error.orig).strip().splitlines()[0] if error.orig else type(error).__name__
        print(f"simuser: error: cannot use the database: {reason}", file=sys.stderr)
        return 1
    return 0
