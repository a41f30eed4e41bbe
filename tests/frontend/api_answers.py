"""What the web form is built from, as the API answers it: ``GET /api/v1/tasks`` (which serves what
``python -m sim.tasks`` prints) and ``/openapi.json``; for the JavaScript tests, which run without a server."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

from backend.app import create_app
from core.settings import Settings
from tests.backend.conftest import REPO_ROOT


def api_answers(data_dir: Path) -> dict[str, Any]:
    """``{"tasks": <GET /api/v1/tasks>, "openapi": </openapi.json>}`` of an app on ``data_dir``."""
    described = subprocess.run(
        [sys.executable, "-m", "sim.tasks"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120, check=True
    )
    openapi = create_app(Settings(simuser_data_dir=data_dir)).openapi()
    return {"tasks": json.loads(described.stdout), "openapi": openapi}
