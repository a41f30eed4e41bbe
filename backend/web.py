"""The web UI's files (``frontend/web``: plain HTML, CSS and ES modules, no build step), served at ``/``."""

from __future__ import annotations

from pathlib import Path

from starlette.exceptions import HTTPException
from starlette.responses import Response
from starlette.staticfiles import StaticFiles
from starlette.types import Scope

#: The UI's folder in the source tree; an installed package without it serves no UI.
WEB_DIR = Path(__file__).resolve().parents[1] / "frontend" / "web"


class WebFiles(StaticFiles):
    """The UI's files, ``index.html`` at ``/``. Mounted after the routes, it sees only paths that no route claims:
    a request other than GET or HEAD there (say, to an API path that does not exist) is a 404, as it was without
    the UI, not StaticFiles' 405."""

    async def get_response(self, path: str, scope: Scope) -> Response:
        if scope["method"] not in ("GET", "HEAD"):
            raise HTTPException(status_code=404)
        return await super().get_response(path, scope)
