"""Request body size limit, enforced before Starlette's multipart parser spools an upload to disk."""

from __future__ import annotations

from fastapi import HTTPException, status
from fastapi.responses import JSONResponse
from starlette.datastructures import Headers
from starlette.types import ASGIApp, Message, Receive, Scope, Send

#: Room for multipart boundaries, part headers and the small form fields around the uploaded file.
MULTIPART_OVERHEAD_BYTES = 64 * 1024


class BodySizeLimit:
    """ASGI middleware: 413 for a body over ``max_body_bytes``, judged by Content-Length and by the bytes read."""

    def __init__(self, app: ASGIApp, *, max_body_bytes: int, message: str) -> None:
        self.app = app
        self.max_body_bytes = max_body_bytes
        self.message = message

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = Headers(scope=scope).get("content-length", "")
        if declared.isdigit() and int(declared) > self.max_body_bytes:
            response = JSONResponse({"detail": self.message}, status_code=status.HTTP_413_CONTENT_TOO_LARGE)
            await response(scope, receive, send)
            return
        received_bytes = 0

        async def receive_within_limit() -> Message:
            # A chunked body declares no length, so its bytes are counted as they arrive.
            nonlocal received_bytes
            message = await receive()
            if message["type"] == "http.request":
                received_bytes += len(message.get("body", b""))
                if received_bytes > self.max_body_bytes:
                    raise HTTPException(status.HTTP_413_CONTENT_TOO_LARGE, self.message)
            return message

        await self.app(scope, receive_within_limit, send)
