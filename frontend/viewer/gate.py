"""The viewer's own check of its token: its port on 127.0.0.1 answers only requests that carry it.

Loopback is no boundary between the users of one machine, so every HTTP request and websocket handshake must
carry the token in `frontend.viewer.TOKEN_HEADER` (the server's proxy adds it). Viser has no hook for this; it
serves both through ``websockets.asyncio.server.serve`` with a ``process_request`` callback, so `requiring_token`
wraps that callback while the Viser server starts, and fails if Viser no longer starts that way.
"""

from __future__ import annotations

import contextlib
import hmac
import inspect
from collections.abc import Awaitable, Callable, Iterator
from http import HTTPStatus
from typing import Any

import websockets.asyncio.server
from websockets.asyncio.server import ServerConnection
from websockets.http11 import Request, Response

from frontend.viewer import TOKEN_HEADER

ProcessRequest = Callable[[ServerConnection, Request], Response | Awaitable[Response | None] | None]
REFUSAL = "this replay is reached through the simuser server; open it from its job\n"


class GateNotInstalled(RuntimeError):
    """Viser started its server some other way: the viewer would be open to anyone on the machine."""


def token_check(token: str, inner: ProcessRequest | None) -> ProcessRequest:
    """A ``process_request`` that answers 403 to a request without ``token``, and passes others to ``inner``."""
    expected = token.encode()

    async def check(connection: ServerConnection, request: Request) -> Response | None:
        presented = request.headers.get(TOKEN_HEADER, "").encode()
        if not hmac.compare_digest(presented, expected):
            return connection.respond(HTTPStatus.FORBIDDEN, REFUSAL)
        if inner is None:
            return None
        response = inner(connection, request)
        return await response if inspect.isawaitable(response) else response

    return check


@contextlib.contextmanager
def requiring_token(token: str) -> Iterator[None]:
    """Within the block, websocket servers started with ``websockets.asyncio.server.serve`` check ``token``;
    raises `GateNotInstalled` at the end of a block in which none started."""
    original = websockets.asyncio.server.serve
    started = []

    def serve(*args: Any, process_request: ProcessRequest | None = None, **kwargs: Any) -> Any:
        started.append(True)
        return original(*args, process_request=token_check(token, process_request), **kwargs)

    websockets.asyncio.server.serve = serve  # type: ignore[misc,assignment]
    try:
        yield
    finally:
        websockets.asyncio.server.serve = original  # type: ignore[misc]
    if not started:
        raise GateNotInstalled("Viser did not start its server through websockets.asyncio.server.serve")
