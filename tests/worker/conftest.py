"""Fixtures: a real server and a real ``python -m worker`` process sharing one data directory, per broker.

The embedded broker (SQLite) by default; the Redis at 127.0.0.1:6379 under a key prefix of its own.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import redis

from tests.backend.conftest import REPO_ROOT, Server, free_port, running_server, server_env
from tests.core.conftest import database_url, session, settings

#: Fixtures: SQLite, then a PostgreSQL database of this test session; settings and a session on it.
__all__ = ["database_url", "session", "settings"]

REDIS_HOST, REDIS_PORT = "127.0.0.1", 6379
#: Short, so that a killed worker's job is requeued within seconds.
WORKER_SETTINGS = {"JOB_HEARTBEAT_S": "0.5", "JOB_LOST_AFTER_S": "3"}
WORKER_START_TIMEOUT_S = 60.0
#: A tiny training: two rollouts of 2 envs x 64 steps.
TINY_TRAINING: dict[str, Any] = {
    "task_params": {"targets_per_episode": 3},
    "ppo": {"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1, "net_arch": [32, 32], "vector_features": 32},
    "training": {"total_steps": 256, "checkpoint_every_steps": 128, "seed": 3},
}
ROLLOUT_STEPS = 2 * 64


def training(total_steps: int) -> dict[str, Any]:
    """`TINY_TRAINING` with another budget."""
    return {**TINY_TRAINING, "training": {**TINY_TRAINING["training"], "total_steps": total_steps}}


class Worker:
    """``python -m worker`` in its own process group, so that a kill takes its pool process along."""

    def __init__(self, env: dict[str, str], log_path: Path) -> None:
        self.env = env
        self.log_path = log_path
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        """Start the worker and wait until it consumes."""
        ready_lines = self.log_path.read_text().count(" ready.") if self.log_path.exists() else 0
        with self.log_path.open("ab") as log:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "worker"],
                cwd=REPO_ROOT,
                env=self.env,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        deadline = time.monotonic() + WORKER_START_TIMEOUT_S
        while self.log_path.read_text().count(" ready.") <= ready_lines:
            if self.process.poll() is not None:
                pytest.fail(f"the worker exited with {self.process.returncode}:\n{self.log_path.read_text()}")
            if time.monotonic() > deadline:
                pytest.fail(f"the worker was not ready in {WORKER_START_TIMEOUT_S:g} s:\n{self.log_path.read_text()}")
            time.sleep(0.2)

    def kill(self) -> None:
        """SIGKILL the worker and its pool process, as a crash or an OOM kill would."""
        assert self.process is not None
        os.killpg(self.process.pid, signal.SIGKILL)
        self.process.wait()

    def stop(self) -> None:
        """Stop the worker: a warm shutdown, or a kill if a job keeps it busy."""
        if self.process is None or self.process.poll() is not None:
            return
        os.killpg(self.process.pid, signal.SIGTERM)
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.kill()


@dataclass(frozen=True)
class Stack:
    """A server and a worker on one data directory and broker, with two users."""

    server: Server
    worker: Worker
    alice: str
    bob: str

    def submit(self, token: str, kind: str, task: dict[str, Any]) -> dict[str, Any]:
        with self.server.client(token) as client:
            response = client.post("/api/v1/jobs", json={"kind": kind, "task": task})
        assert response.status_code == 202, response.text
        job: dict[str, Any] = response.json()
        return job

    def job(self, token: str, job_id: str) -> dict[str, Any]:
        with self.server.client(token) as client:
            response = client.get(f"/api/v1/jobs/{job_id}")
        assert response.status_code == 200, response.text
        job: dict[str, Any] = response.json()
        return job

    def wait_for(
        self, token: str, job_id: str, done: Callable[[dict[str, Any]], bool], timeout_s: float = 90.0
    ) -> dict[str, Any]:
        """Poll the job until ``done(job)``; fail with the job and the worker's log otherwise."""
        deadline = time.monotonic() + timeout_s
        while True:
            job = self.job(token, job_id)
            if done(job):
                return job
            if time.monotonic() > deadline:
                log = self.worker.log_path.read_text()[-6000:]
                pytest.fail(f"job {job_id} did not get there in {timeout_s:g} s: {job}\nworker log:\n{log}")
            time.sleep(0.25)

    def wait_until_finished(self, token: str, job_id: str, timeout_s: float = 90.0) -> dict[str, Any]:
        finished = {"succeeded", "failed", "cancelled"}
        return self.wait_for(token, job_id, lambda job: job["status"] in finished, timeout_s)

    def run_dir(self, job_id: str) -> Path:
        return self.server.artifacts_dir / "jobs" / job_id / "run"


def _stack(tmp_path_factory: pytest.TempPathFactory, name: str, extra_env: dict[str, str]) -> Iterator[Stack]:
    data_dir = tmp_path_factory.mktemp(f"data-{name}")
    logs = tmp_path_factory.mktemp(f"logs-{name}")
    env = {**server_env(data_dir, None, free_port()), **WORKER_SETTINGS, **extra_env}
    with running_server(env, logs / "server.log") as server:
        worker = Worker(env, logs / "worker.log")
        worker.start()
        try:
            yield Stack(server, worker, server.create_user("alice"), server.create_user("bob"))
        finally:
            worker.stop()


@pytest.fixture(scope="session")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    """Server and worker on the embedded broker."""
    yield from _stack(tmp_path_factory, "embedded", {})


@pytest.fixture(scope="session")
def redis_stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    """Server and worker on the Redis at 127.0.0.1:6379; their keys carry a prefix of their own, deleted after."""
    try:
        socket.create_connection((REDIS_HOST, REDIS_PORT), timeout=5).close()
    except OSError as error:
        pytest.skip(f"Redis at {REDIS_HOST}:{REDIS_PORT} is unreachable ({error})")
    prefix = f"simuser-test-{uuid.uuid4().hex[:12]}:"
    extra_env = {"REDIS_URL": f"redis://{REDIS_HOST}:{REDIS_PORT}/0", "REDIS_KEY_PREFIX": prefix}
    try:
        yield from _stack(tmp_path_factory, "redis", extra_env)
    finally:
        client = redis.Redis(host=REDIS_HOST, port=REDIS_PORT)
        keys = list(client.scan_iter(match=f"{prefix}*"))
        if keys:
            client.delete(*keys)
        client.close()
