"""``GET /api/v1/tasks`` over HTTP against a real server (SQLite, then PostgreSQL), and the child process that
describes the tasks, failing in each way it can."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from backend.services.tasks import TaskCatalog, TasksUnavailable, describe_tasks
from tests.backend.conftest import REPO_ROOT, Server, free_port, running_server, server_env


def sim_tasks() -> dict[str, Any]:
    """What ``python -m sim.tasks`` prints."""
    result = subprocess.run(
        [sys.executable, "-m", "sim.tasks"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120, check=True
    )
    described: dict[str, Any] = json.loads(result.stdout)
    return described


def python(code: str) -> list[str]:
    return [sys.executable, "-c", code]


def test_the_tasks_are_listed_with_their_parameters_as_json_schema(server: Server, alice: str) -> None:
    with server.client(alice) as client:
        answer = client.get("/api/v1/tasks")
    with server.client() as client:
        anonymous = client.get("/api/v1/tasks")
    assert answer.status_code == 200, answer.text
    assert anonymous.status_code == 401
    tasks = {task["name"]: task for task in answer.json()["tasks"]}
    assert list(tasks) == ["choice_reaction", "pointing", "remote_driving", "tracking"]
    for task in tasks.values():
        assert task["parameters"]["type"] == task["job_parameters"]["type"] == "object"
        assert task["parameters"]["properties"] and task["env_id"].startswith("sim/")
    pointing = tasks["pointing"]
    assert pointing["variants"] == ["random", "iso", "device"] and pointing["takes_devices"] is True
    dwell = pointing["job_parameters"]["properties"]["dwell_time_s"]
    assert (dwell["type"], dwell["exclusiveMinimum"], dwell["maximum"], dwell["default"]) == ("number", 0, 10, 0.5)
    assert (tasks["tracking"]["variants"], tasks["tracking"]["takes_devices"]) == ([], False)
    assert answer.json() == sim_tasks()


def test_the_tasks_are_described_once_and_a_failure_is_asked_again(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    code = (
        f"import pathlib, subprocess, sys; p = pathlib.Path({str(runs)!r}); p.write_text(p.read_text() + 'x') "
        "if p.exists() else p.write_text('x'); sys.stdout.write(subprocess.check_output([sys.executable, '-m', "
        "'sim.tasks'], text=True))"
    )
    catalog = TaskCatalog(timeout_s=60, command=python(code))
    assert catalog.task("pointing") is not None and catalog.task("nonesuch") is None
    assert [task.name for task in catalog.describe().tasks][1] == "pointing"
    assert runs.read_text() == "x"
    failing = TaskCatalog(timeout_s=60, command=python(f"open({str(runs)!r}, 'a').write('y'); raise SystemExit(3)"))
    for _ in range(2):
        with pytest.raises(TasksUnavailable, match=r"^the task descriptions failed \(exit status 3\)$"):
            failing.describe()
    assert runs.read_text() == "xyy"


@pytest.mark.parametrize(
    ("code", "message"),
    [
        ("import time; time.sleep(30)", r"^the task descriptions did not come within 0.5 s$"),
        ("print('{\"tasks\": 3}')", r"^the task descriptions are not as expected$"),
        (
            "import json; print(json.dumps({'tasks': [{'name': 'x', 'title': 'X', 'env_id': 'x', 'description': '', "
            "'parameters': {'type': 'nonesuch'}, 'job_parameters': {}, 'variants': [], 'takes_devices': False}]}))",
            r"^the task descriptions are not as expected$",
        ),
    ],
)
def test_a_description_that_does_not_come_or_makes_no_sense_is_refused(code: str, message: str) -> None:
    with pytest.raises(TasksUnavailable, match=message):
        describe_tasks(0.5 if "sleep" in code else 60, python(code))


def test_without_the_tasks_listing_answers_503_in_one_line(tmp_path: Path) -> None:
    # No child process describes the tasks within a millisecond.
    env = {**server_env(tmp_path / "data", None, free_port()), "TASK_DESCRIBE_TIMEOUT_S": "0.001"}
    with running_server(env, tmp_path / "server.log") as server:
        token = server.create_user("hurried")
        with server.client(token) as client:
            listed = client.get("/api/v1/tasks")
    assert listed.status_code == 503
    assert listed.json() == {"detail": "the task descriptions did not come within 0.001 s; try again later"}
