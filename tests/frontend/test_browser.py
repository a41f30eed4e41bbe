"""The web UI in Debian's Chromium, driven by playwright-core (tests/frontend/browser/*.mjs), against a real
platform: ``python -m backend serve`` and a ``python -m worker`` on the embedded broker, and users made with the
CLI. The whole flow (flow.mjs) signs in, uploads a device and sees a bad one refused, evaluates the shipped user on
the device, watches the progress reach 100 %, checks the results against the API's summary, downloads the report,
opens the replay and waits for its scene, compares two evaluations, deletes the device and signs out. The study
flow (studies.mjs) plans a design study over a device with a grid, sees a plan out of reach refused, follows the
study to its end and checks its results against the API's analysis. The device flow (devices.mjs) trains a user on
an uploaded panel of buttons from its card and evaluates it there.

Screenshots of every page land in ``test-artifacts/screenshots/`` and each flow's log in
``test-artifacts/browser-<flow>.log``; the time from "Replay" to the viewer's first scene frame is printed.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.backend.conftest import REPO_ROOT, Server, free_port, running_server, server_env
from tests.worker.conftest import WORKER_SETTINGS, Worker

BROWSER_DIR = REPO_ROOT / "tests" / "frontend" / "browser"
ARTIFACTS_DIR = REPO_ROOT / "test-artifacts"
SCREENSHOT_DIR = ARTIFACTS_DIR / "screenshots"
CHROMIUM = Path("/usr/bin/chromium")
#: The flow runs two short evaluations on a busy 2-core machine.
FLOW_TIMEOUT_S = 900
EVALUATION_TIMEOUT_S = 420
#: The study flow runs a pilot evaluation, then a study of two conditions and their comparison.
STUDY_FLOW_TIMEOUT_S = 1200
STUDY_TIMEOUT_S = 720


@pytest.fixture(scope="module")
def platform(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """A server and a worker on one data directory and the embedded broker."""
    data_dir = tmp_path_factory.mktemp("data-browser")
    logs = tmp_path_factory.mktemp("logs-browser")
    env = {**server_env(data_dir, None, free_port()), **WORKER_SETTINGS}
    with running_server(env, logs / "server.log") as server:
        worker = Worker(env, logs / "worker.log")
        worker.start()
        try:
            yield server
        finally:
            worker.stop()


def _browser_tools() -> str:
    """The node binary; fails (not skips) when a piece is missing: scripts/setup.sh installs all of them."""
    node = shutil.which("node")
    playwright = BROWSER_DIR / "node_modules" / "playwright-core"
    missing = [
        what
        for what, present in (
            ("node (Debian package nodejs)", node is not None),
            (f"Chromium at {CHROMIUM} (Debian package chromium)", CHROMIUM.exists()),
            ("playwright-core (npm ci in tests/frontend/browser)", playwright.is_dir()),
        )
        if not present
    ]
    if missing:
        pytest.fail(f"missing for the browser test: {', '.join(missing)}; run scripts/setup.sh")
    assert node is not None
    return node


def _run_flow(platform: Server, user: str, script: str, timeout_s: int, **settings: str) -> str:
    """Run the flow ``script`` as a new user ``user`` with its ``settings`` (environment variables); its output,
    also written to ``test-artifacts/browser-<script's stem>.log``, once it has passed."""
    node = _browser_tools()
    SCREENSHOT_DIR.mkdir(parents=True, exist_ok=True)
    env = {
        **os.environ,
        "SIMUSER_URL": platform.base_url,
        "SIMUSER_TOKEN": platform.create_user(user),
        "SCREENSHOT_DIR": str(SCREENSHOT_DIR),
        "CHROMIUM_PATH": str(CHROMIUM),
        **settings,
    }
    result = subprocess.run(
        [node, script], cwd=BROWSER_DIR, env=env, capture_output=True, text=True, timeout=timeout_s, check=False
    )
    log = result.stdout + result.stderr
    (ARTIFACTS_DIR / f"browser-{Path(script).stem}.log").write_text(log)
    print(log)
    assert result.returncode == 0, f"the browser flow {script} failed:\n{log[-8000:]}"
    assert "flow: passed" in result.stdout
    return result.stdout


@pytest.mark.slow
def test_a_designer_goes_through_the_whole_flow_in_the_browser(platform: Server) -> None:
    if SCREENSHOT_DIR.exists():
        shutil.rmtree(SCREENSHOT_DIR)
    output = _run_flow(platform, "designer", "flow.mjs", FLOW_TIMEOUT_S, EVALUATION_TIMEOUT_S=str(EVALUATION_TIMEOUT_S))
    timing = [line for line in output.splitlines() if line.startswith("replay_first_frame_ms:")]
    assert timing, "the flow did not measure the replay"
    print(f"Replay -> first scene frame: {timing[0].split(':', 1)[1].strip()} ms")


@pytest.mark.slow
def test_a_designer_trains_a_user_on_their_own_device_in_the_browser(platform: Server) -> None:
    _run_flow(platform, "trainer", "devices.mjs", FLOW_TIMEOUT_S, TRAINING_TIMEOUT_S=str(EVALUATION_TIMEOUT_S))


@pytest.mark.slow
def test_a_designer_runs_a_design_study_in_the_browser(platform: Server) -> None:
    _run_flow(platform, "planner", "studies.mjs", STUDY_FLOW_TIMEOUT_S, STUDY_TIMEOUT_S=str(STUDY_TIMEOUT_S))
