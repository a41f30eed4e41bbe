"""Fixtures: a real ``python -m backend serve`` process per database (SQLite, PostgreSQL), reached over HTTP."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

from tests.core.conftest import database_url, session, settings

#: Fixtures: SQLite, then a PostgreSQL database of this test session; settings and a session on it.
__all__ = ["database_url", "session", "settings"]

REPO_ROOT = Path(__file__).resolve().parents[2]
#: Small, so that the size tests send little; the CLI and server get it through MAX_UPLOAD_BYTES.
TEST_MAX_UPLOAD_BYTES = 64 * 1024
SERVER_START_TIMEOUT_S = 60.0
#: Generous: every upload starts the device checker, and the machine may be busy.
HTTP_TIMEOUT_S = 120.0

BUTTON_XML = b"""<mujoco model="button">
  <worldbody>
    <body name="panel" pos="0 0 0.1">
      <geom name="plate" type="box" size="0.05 0.05 0.01"/>
      <body name="button">
        <joint name="press" type="slide" axis="0 0 1" range="-0.01 0"/>
        <geom name="cap" type="cylinder" size="0.01 0.005" pos="0 0 0.015"/>
        <site name="target" pos="0 0 0.02" size="0.005"/>
        <site name="rim" pos="0.01 0 0.02" size="0.002"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

#: Well-formed XML that MuJoCo does not compile: a box needs three half-sizes.
UNCOMPILABLE_XML = b"""<mujoco model="broken">
  <worldbody>
    <body name="panel"><geom name="plate" type="box" size="0.05 0.05"/></body>
  </worldbody>
</mujoco>
"""


@dataclass(frozen=True)
class Server:
    """A running backend: its URL, data directory and the environment its CLI needs."""

    base_url: str
    data_dir: Path
    env: dict[str, str]
    pid: int = 0
    """The server's process id (0 for one this test session did not start)."""

    @property
    def artifacts_dir(self) -> Path:
        return self.data_dir / "artifacts"

    def cli(self, *args: str) -> subprocess.CompletedProcess[str]:
        """``python -m backend ARGS`` against this server's database."""
        return subprocess.run(
            [sys.executable, "-m", "backend", *args],
            cwd=REPO_ROOT,
            env=self.env,
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )

    def create_user(self, name: str) -> str:
        """Create a user with the CLI and return their token."""
        result = self.cli("users", "create", name)
        assert result.returncode == 0, result.stderr
        return result.stdout.strip().splitlines()[-1]

    def client(self, token: str | None = None) -> httpx.Client:
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        return httpx.Client(base_url=self.base_url, headers=headers, timeout=HTTP_TIMEOUT_S)


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def server_env(data_dir: Path, database_url: str | None, port: int) -> dict[str, str]:
    """The environment of the server and its CLI: this data dir and database, the small test upload limit."""
    env = {key: value for key, value in os.environ.items() if key not in ("DATABASE_URL", "REDIS_URL")}
    env.update(SIMUSER_DATA_DIR=str(data_dir), PORT=str(port), MAX_UPLOAD_BYTES=str(TEST_MAX_UPLOAD_BYTES))
    if database_url is not None:
        env["DATABASE_URL"] = database_url
    return env


@pytest.fixture(scope="session")
def server(database_url: str | None, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """``python -m backend serve`` on a free port, once /healthz answers."""
    data_dir = tmp_path_factory.mktemp("data")
    env = server_env(data_dir, database_url, _free_port())
    with running_server(env, tmp_path_factory.mktemp("logs") / "server.log") as running:
        yield running


@pytest.fixture(scope="session")
def alice(server: Server) -> str:
    """The token of a user who owns devices in these tests."""
    return server.create_user("alice")


@pytest.fixture(scope="session")
def bob(server: Server) -> str:
    """The token of another user, who must not see alice's devices."""
    return server.create_user("bob")


def stored_files(server: Server) -> set[Path]:
    """Every file under the server's artifacts directory, temporary ones included."""
    if not server.artifacts_dir.exists():
        return set()
    return {path for path in server.artifacts_dir.rglob("*") if path.is_file()}


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    return _free_port()


def api_is_up(response: httpx.Response) -> bool:
    """Whether a ``/healthz`` answer shows the API serving: its database answers, whether a worker runs (200)
    or none does yet (503, ``worker: down``)."""
    if response.status_code not in (200, 503):
        return False
    try:
        return bool(response.json().get("database") == "ok")
    except ValueError:
        return False


@contextmanager
def running_server(env: dict[str, str], log_path: Path) -> Iterator[Server]:
    """``python -m backend serve`` with ``env`` (from `server_env`, plus any other settings), once /healthz shows
    it serving (`api_is_up`: these servers start without a worker)."""
    with log_path.open("ab") as log:
        process = subprocess.Popen(
            [sys.executable, "-m", "backend", "serve"], cwd=REPO_ROOT, env=env, stdout=log, stderr=subprocess.STDOUT
        )
    running = Server(
        base_url=f"http://127.0.0.1:{env['PORT']}", data_dir=Path(env["SIMUSER_DATA_DIR"]), env=env, pid=process.pid
    )
    try:
        deadline = time.monotonic() + SERVER_START_TIMEOUT_S
        while True:
            if process.poll() is not None:
                pytest.fail(f"the server exited with {process.returncode}:\n{log_path.read_text()}")
            try:
                if api_is_up(httpx.get(f"{running.base_url}/healthz", timeout=2)):
                    break
            except httpx.TransportError:
                pass
            if time.monotonic() > deadline:
                pytest.fail(f"no answer from /healthz in {SERVER_START_TIMEOUT_S:g} s:\n{log_path.read_text()}")
            time.sleep(0.2)
        yield running
    finally:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
