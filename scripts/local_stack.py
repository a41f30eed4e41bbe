"""Processes for the measurement scripts: a real ``python -m backend serve`` (and ``python -m worker``) on loopback."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx

REPO_ROOT = Path(__file__).resolve().parents[1]
START_TIMEOUT_S = 60.0


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def stack_env(data_dir: Path, port: int, database_url: str | None = None) -> dict[str, str]:
    """The environment of the server, worker and CLI: this data dir, port and database, no Redis."""
    env = {key: value for key, value in os.environ.items() if key not in ("DATABASE_URL", "REDIS_URL")}
    env.update(SIMUSER_DATA_DIR=str(data_dir), PORT=str(port), HOST="127.0.0.1")
    if database_url:
        env["DATABASE_URL"] = database_url
    return env


def _stop(process: subprocess.Popen[bytes]) -> None:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


def api_is_up(response: httpx.Response) -> bool:
    """Whether a ``/healthz`` answer shows the API serving: its database answers, a worker or none (503)."""
    if response.status_code not in (200, 503):
        return False
    try:
        return bool(response.json().get("database") == "ok")
    except ValueError:
        return False


@contextmanager
def running(command: list[str], env: dict[str, str], log_path: Path, ready_url: str | None = None) -> Iterator[None]:
    """Run ``command`` in its own process group until the block ends; with ``ready_url`` (a ``/healthz``), once
    the API answers it (`api_is_up`)."""
    with log_path.open("ab") as log:
        process = subprocess.Popen(
            command, cwd=REPO_ROOT, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
        )
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while ready_url is not None:
            if process.poll() is not None:
                raise RuntimeError(f"{' '.join(command)} exited with {process.returncode}; see {log_path}")
            try:
                if api_is_up(httpx.get(ready_url, timeout=2)):
                    break
            except httpx.TransportError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError(f"no answer from {ready_url} in {START_TIMEOUT_S:g} s; see {log_path}")
            time.sleep(0.2)
        yield
    finally:
        _stop(process)


@contextmanager
def running_server(env: dict[str, str], log_path: Path) -> Iterator[str]:
    """``python -m backend serve`` with ``env``; yields its base URL once /healthz shows it serving (workers may
    start later)."""
    base_url = f"http://127.0.0.1:{env['PORT']}"
    with running([sys.executable, "-m", "backend", "serve"], env, log_path, ready_url=f"{base_url}/healthz"):
        yield base_url
