"""Replays: ``POST /api/v1/jobs/{id}/replay`` opens one; ``/replay/{token}/`` is its viewer, proxied.

The viewer (Viser) listens on 127.0.0.1 only. The proxy forwards GETs (its page) and its websocket; the token
in the path is the only key, because a browser tab or iframe cannot send the API's bearer token. Only the
job's owner gets a token, and it dies with its viewer. The proxy hands the token on in
`frontend.viewer.TOKEN_HEADER`: the viewer's port refuses whatever comes without it.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from typing import Annotated, Any, cast
from uuid import UUID

import httpx
import websockets
from fastapi import APIRouter, Depends, HTTPException, Request, WebSocket, status
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import PlainTextResponse, RedirectResponse, Response
from pydantic import BaseModel, Field
from starlette.types import ASGIApp
from starlette.websockets import WebSocketDisconnect
from websockets.asyncio.client import ClientConnection
from websockets.typing import Subprotocol

from backend.api.deps import CurrentUser, SessionDep, SettingsDep
from backend.schemas import ErrorOut
from backend.services.jobs import JobNotFound
from backend.services.replay import (
    ReplayManager,
    ReplayNotAvailable,
    ReplayUnavailable,
    TooManyReplays,
    Viewer,
    replay_results,
)
from frontend.viewer import TOKEN_HEADER

logger = logging.getLogger(__name__)

REPLAY_PREFIX = "/replay"
#: The viewer answers from memory; a slow answer means it is stuck.
PROXY_TIMEOUT_S = 30.0
#: Response headers of the viewer's page passed on to the browser.
_PASSED_HEADERS = ("content-type", "content-encoding", "content-length", "last-modified", "etag")
#: The token is in the URL: keep it out of Referer headers and caches.
_PRIVATE_HEADERS = {"Referrer-Policy": "no-referrer", "Cache-Control": "no-store"}
_NO_REPLAY = "no such replay: its link is wrong or its viewer has stopped; open the replay again from its job"

router = APIRouter(prefix="/jobs", tags=["replay"])
proxy_router = APIRouter(prefix=REPLAY_PREFIX, include_in_schema=False)


class ReplayOut(BaseModel):
    """Where the 3D replay of an evaluation runs."""

    url: str = Field(
        description="Path of the replay on this server, ending in '/', to open in a new tab or an iframe. "
        "It needs no token header and works while the viewer runs (it stops after REPLAY_IDLE_S without a browser)."
    )


def _replays(app: ASGIApp) -> ReplayManager:
    return cast(ReplayManager, cast(Any, app).state.replays)


def get_replays(request: Request) -> ReplayManager:
    """The app's replay viewers."""
    return _replays(request.app)


ReplaysDep = Annotated[ReplayManager, Depends(get_replays)]


@router.post(
    "/{job_id}/replay",
    responses={
        404: {"model": ErrorOut, "description": "No such job in your account."},
        409: {"model": ErrorOut, "description": "The job is not a succeeded evaluation with stored trajectories."},
        429: {"model": ErrorOut, "description": "You have REPLAY_MAX_VIEWERS_PER_USER replays open already."},
        503: {"model": ErrorOut, "description": "REPLAY_MAX_VIEWERS are open on this server, or the viewer failed."},
    },
)
async def open_replay(
    job_id: UUID, session: SessionDep, settings: SettingsDep, user: CurrentUser, replays: ReplaysDep
) -> ReplayOut:
    """Start (or reuse) the 3D replay of one of your succeeded evaluations and answer once it is ready (seconds):
    the arm, targets and device moving as they did, with a timeline, play/pause, speed, episode and trial
    selection, the fingertip's path, muscle activations and the eye camera's view."""
    try:
        results_dir = await run_in_threadpool(replay_results, session, settings.artifacts_dir, user.id, str(job_id))
    except JobNotFound as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error)) from error
    except ReplayNotAvailable as error:
        raise HTTPException(status.HTTP_409_CONFLICT, str(error)) from error
    try:
        viewer = await replays.open(str(job_id), user.id, results_dir)
    except TooManyReplays as error:
        raise HTTPException(status.HTTP_429_TOO_MANY_REQUESTS, str(error)) from error
    except ReplayUnavailable as error:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, str(error)) from error
    return ReplayOut(url=f"{REPLAY_PREFIX}/{viewer.token}/")


def _viewer(request: Request, token: str) -> Viewer:
    viewer = _replays(request.app).find(token)
    if viewer is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, _NO_REPLAY)
    return viewer


@proxy_router.get("/{token}")
async def replay_without_slash(token: str, request: Request) -> RedirectResponse:
    """The page's relative URLs and its websocket need the trailing slash."""
    _viewer(request, token)
    return RedirectResponse(f"{REPLAY_PREFIX}/{token}/", status_code=status.HTTP_307_TEMPORARY_REDIRECT)


@proxy_router.get("/{token}/{path:path}")
async def replay_page(token: str, path: str, request: Request) -> Response:
    """A file of the viewer's web client (``/`` is its page), as the viewer serves it."""
    viewer = _viewer(request, token)
    if any(ord(character) < 0x20 or character == "\x7f" for character in path):
        raise HTTPException(status.HTTP_404_NOT_FOUND, "no such file in the replay viewer")
    headers = {"Accept-Encoding": request.headers.get("accept-encoding", "identity"), TOKEN_HEADER: viewer.token}
    try:
        async with (
            httpx.AsyncClient(timeout=PROXY_TIMEOUT_S) as client,
            client.stream("GET", f"http://127.0.0.1:{viewer.port}/{path}", headers=headers) as upstream,
        ):
            # Raw: the browser gets the viewer's (gzip) encoding as it is.
            body = b"".join([chunk async for chunk in upstream.aiter_raw()])
    except httpx.TransportError as error:
        logger.warning("replay viewer of job %s did not answer: %r", viewer.job_id, error)
        raise HTTPException(status.HTTP_502_BAD_GATEWAY, "the replay viewer is not answering") from error
    passed = {name: upstream.headers[name] for name in _PASSED_HEADERS if name in upstream.headers}
    return Response(body, status_code=upstream.status_code, headers={**passed, **_PRIVATE_HEADERS})


@proxy_router.websocket("/{token}")
@proxy_router.websocket("/{token}/")
async def replay_socket(websocket: WebSocket, token: str) -> None:
    """The viewer's websocket (the page connects to its own URL without the trailing slash)."""
    viewer = _replays(websocket.app).find(token)
    if viewer is None:
        await websocket.send_denial_response(PlainTextResponse(_NO_REPLAY, status.HTTP_404_NOT_FOUND))
        return
    offered = [Subprotocol(name) for name in websocket.scope.get("subprotocols", [])]
    try:
        upstream = await websockets.connect(
            f"ws://127.0.0.1:{viewer.port}/",
            subprotocols=offered or None,
            additional_headers={TOKEN_HEADER: viewer.token},
            # Scene messages carry whole meshes; Viser sends them uncompressed by design.
            max_size=None,
            compression=None,
            open_timeout=PROXY_TIMEOUT_S,
        )
    except (OSError, TimeoutError, websockets.InvalidHandshake) as error:
        logger.warning("replay viewer of job %s refused the websocket: %r", viewer.job_id, error)
        await websocket.send_denial_response(
            PlainTextResponse("the replay viewer is not answering", status.HTTP_502_BAD_GATEWAY)
        )
        return
    async with upstream:
        await websocket.accept(subprotocol=upstream.subprotocol)
        await _bridge(websocket, upstream)


async def _bridge(browser: WebSocket, viewer: ClientConnection) -> None:
    """Pass messages both ways until either side closes, then close the other."""

    async def to_viewer() -> None:
        while True:
            message = await browser.receive()
            if message["type"] == "websocket.disconnect":
                return
            data = message.get("bytes")
            await viewer.send(data if data is not None else message.get("text", ""))

    async def to_browser() -> None:
        async for data in viewer:
            if isinstance(data, bytes):
                await browser.send_bytes(data)
            else:
                await browser.send_text(data)

    pumps = [asyncio.ensure_future(to_viewer()), asyncio.ensure_future(to_browser())]
    done, pending = await asyncio.wait(pumps, return_when=asyncio.FIRST_COMPLETED)
    for pump in pending:
        pump.cancel()
    await asyncio.gather(*pending, return_exceptions=True)
    for pump in done:
        error = pump.exception()
        if error is not None and not isinstance(error, WebSocketDisconnect | websockets.ConnectionClosed):
            logger.warning("replay proxy of a websocket ended with %r", error)
    # The viewer went away (or the browser did, and closing again is harmless).
    with contextlib.suppress(RuntimeError, WebSocketDisconnect):
        await browser.close(code=1001)
