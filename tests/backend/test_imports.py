"""The backend must stay free of MuJoCo, torch, `sim` and the worker: building the app loads none of them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from tests.backend.conftest import REPO_ROOT

PROBE = """
import sys
from backend.app import create_app
from backend.cli import main
from core.settings import Settings
create_app(Settings(simuser_data_dir=sys.argv[1]))
print(sorted(name for name in ("mujoco", "torch", "sim", "worker") if name in sys.modules))
"""


def test_building_the_app_imports_no_simulator_and_no_worker(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-c", PROBE, str(tmp_path)], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"
