"""Request body size limit, enforced before Starlette's multipart parser spools an upload to disk."""

from __future__ import annotations

from dataclasses import dataclass

from fastapi import HTTPException, status
from fastapi.responses import JSONResponse
from starlette.datastructures import Headers
from starlette.types import ASGIApp, Message, Receive, Scope, Send

#: Room for multipart boundaries, part headers and the small form fields around the uploaded file.
MULTIPART_OVERHEAD_BYTES = 64 * 1024


@dataclass(frozen=True)
class BodyLimit:
    """The largest body a request may send, and the one line a 413 says."""

    max_bytes: int
    message: str


class BodySizeLimit:
    """ASGI middleware: 413 for a body over its limit, judged by Content-Length and by the bytes read, before
    anything parses it.

    Uploads (``POST`` to one of ``upload_paths``) get ``upload``; every other request gets ``other``, small, as
    JSON bodies are parsed whole into memory.
    """

    def __init__(self, app: ASGIApp, *, upload: BodyLimit, other: BodyLimit, upload_paths: frozenset[str]) -> None:
        self.app = app
        self.upload = upload
        self.other = other
        self.upload_paths = upload_paths

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        is_upload = scope["method"] == "POST" and scope["path"].rstrip("/") in self.upload_paths
        limit = self.upload if is_upload else self.other
        declared = Headers(scope=scope).get("content-length", "")
        if declared.isdigit() and int(declared) > limit.max_bytes:
            response = JSONResponse({"detail": limit.message}, status_code=status.HTTP_413_CONTENT_TOO_LARGE)
            await response(scope, receive, send)
            return
        received_bytes = 0

        async def receive_within_limit() -> Message:
            # A chunked body declares no length, so its bytes are counted as they arrive.
            nonlocal received_bytes
            message = await receive()
            if message["type"] == "http.request":
                received_bytes += len(message.get("body", b""))
                if received_bytes > limit.max_bytes:
                    raise HTTPException(status.HTTP_413_CONTENT_TOO_LARGE, limit.message)
            return message

        await self.app(scope, receive_within_limit, send)
