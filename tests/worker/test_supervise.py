"""The supervised worker (``python -m worker.supervise``) with a real server, over HTTP: a killed worker shows
as down in /healthz and is replaced, and a stop lets the running training checkpoint and go back to the queue.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest

from core.liveness import liveness_dir
from tests.backend.conftest import REPO_ROOT, free_port, running_server, server_env
from tests.worker.conftest import ROLLOUT_STEPS, TINY_TRAINING, WORKER_SETTINGS, Stack, Worker

#: A worker is down after a second of silence, so that the gap before its replacement is ready shows.
SUPERVISED_SETTINGS = {**WORKER_SETTINGS, "WORKER_DOWN_AFTER_S": "1"}
START_TIMEOUT_S = 60.0
#: One short episode of the shipped user: the quickest job that a worker really runs.
TINY_EVALUATION = {"user": "shipped:pointing", "episodes": 1, "rate_hz": 20}


class Supervisor:
    """``python -m worker.supervise`` in its own session, as `make run` starts it."""

    def __init__(self, env: dict[str, str], log_path: Path, artifacts_dir: Path) -> None:
        self.env = env
        self.log_path = log_path
        self.liveness = liveness_dir(artifacts_dir)
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        with self.log_path.open("ab") as log:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "worker.supervise"],
                cwd=REPO_ROOT,
                env=self.env,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )

    def worker_pid(self) -> int | None:
        """The main process of the worker that beat last, from its liveness file."""
        files = sorted(self.liveness.glob("*.json"), key=lambda path: path.stat().st_mtime)
        return int(json.loads(files[-1].read_text())["pid"]) if files else None

    def stop(self, timeout_s: float = 60.0) -> int:
        """SIGTERM to the supervisor only, as run.sh sends it; its exit status."""
        assert self.process is not None
        self.process.send_signal(signal.SIGTERM)
        try:
            return self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(self.process.pid, signal.SIGKILL)
            pytest.fail(f"the supervisor did not stop in {timeout_s:g} s:\n{self.log_path.read_text()[-6000:]}")


@dataclass(frozen=True)
class Supervised:
    stack: Stack
    supervisor: Supervisor

    def health(self) -> httpx.Response:
        return httpx.get(f"{self.stack.server.base_url}/healthz", timeout=10)

    def wait_for_health(self, ready: Callable[[httpx.Response], bool], what: str, timeout_s: float) -> float:
        """Poll /healthz until ``ready``; the time it took."""
        started = time.monotonic()
        while not ready(response := self.health()):
            if time.monotonic() - started > timeout_s:
                log = self.supervisor.log_path.read_text()[-6000:]
                pytest.fail(f"/healthz did not show {what} in {timeout_s:g} s: {response.text}\nlog:\n{log}")
            time.sleep(0.05)
        return time.monotonic() - started


def worker_up(response: httpx.Response) -> bool:
    return response.status_code == 200 and response.json()["worker"] == "ok"


def worker_down(response: httpx.Response) -> bool:
    return response.status_code == 503 and response.json()["worker"] == "down"


@pytest.fixture(scope="module")
def supervised(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Supervised]:
    data_dir = tmp_path_factory.mktemp("data-supervised")
    logs = tmp_path_factory.mktemp("logs-supervised")
    env = {**server_env(data_dir, None, free_port()), **SUPERVISED_SETTINGS}
    with running_server(env, logs / "server.log") as server:
        supervisor = Supervisor(env, logs / "supervisor.log", server.artifacts_dir)
        supervisor.start()
        # The stack's worker is never started: it only points the failure messages at the supervisor's log.
        stack = Stack(server, Worker(env, supervisor.log_path), server.create_user("alice"), server.create_user("bob"))
        running = Supervised(stack, supervisor)
        try:
            running.wait_for_health(worker_up, "a worker", START_TIMEOUT_S)
            yield running
        finally:
            if supervisor.process is not None and supervisor.process.poll() is None:
                supervisor.stop()


@pytest.mark.slow
def test_a_killed_worker_shows_as_down_and_its_replacement_serves_the_next_job(supervised: Supervised) -> None:
    stack, supervisor = supervised.stack, supervised.supervisor
    killed = supervisor.worker_pid()
    assert killed is not None
    os.kill(killed, signal.SIGKILL)  # the main process only: its pool process dies with it
    killed_at = time.monotonic()
    job = stack.submit(stack.alice, "evaluate", TINY_EVALUATION)

    supervised.wait_for_health(worker_down, "the worker down", 30)
    down = supervised.health().json()
    assert down["status"] == "degraded" and down["database"] == "ok" and down["workers"] == 0
    assert "no worker has been alive for 1 s" in down["detail"]
    supervised.wait_for_health(worker_up, "a new worker", START_TIMEOUT_S)
    assert supervisor.worker_pid() != killed
    finished = stack.wait_until_finished(stack.alice, job["id"], timeout_s=60)
    assert finished["status"] == "succeeded", finished
    assert time.monotonic() - killed_at < 60
    assert "exited with status -9" in supervisor.log_path.read_text()


@pytest.mark.slow
def test_a_stopped_worker_checkpoints_the_training_which_resumes_on_the_next(supervised: Supervised) -> None:
    stack, supervisor = supervised.stack, supervised.supervisor
    total = 200 * ROLLOUT_STEPS
    # No periodic checkpoint: the only one is the stop's.
    budget = {**TINY_TRAINING["training"], "total_steps": total, "checkpoint_every_steps": total}
    task: dict[str, Any] = {**TINY_TRAINING, "training": budget}
    job = stack.submit(stack.alice, "train", task)
    stack.wait_for(stack.alice, job["id"], lambda job: job["progress"].get("steps_done", 0) > 0, timeout_s=60)

    assert supervisor.stop() == 0
    stopped = stack.job(stack.alice, job["id"])
    steps = stopped["progress"]["steps_done"]
    # Queued again, with its attempt given back; the checkpoint holds every step it reported.
    assert (stopped["status"], stopped["attempts"]) == ("queued", 0)
    assert 0 < steps < total
    checkpoints = sorted((stack.run_dir(job["id"]) / "checkpoints").glob("step_*.zip"))
    assert [path.name for path in checkpoints] == [f"step_{steps}.zip"]
    # A graceful stop removes the worker's liveness file: it is down at once.
    assert worker_down(supervised.health())

    supervisor.start()
    resumed = stack.wait_for(
        stack.alice, job["id"], lambda job: job["progress"].get("resumed_from_step") is not None, timeout_s=60
    )
    assert (resumed["status"], resumed["attempts"], resumed["progress"]["resumed_from_step"]) == ("running", 1, steps)
    with stack.server.client(stack.alice) as client:
        assert client.post(f"/api/v1/jobs/{job['id']}/cancel").status_code == 200
    assert stack.wait_until_finished(stack.alice, job["id"])["status"] == "cancelled"
