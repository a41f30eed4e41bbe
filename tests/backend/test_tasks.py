"""``GET /api/v1/tasks`` and the evaluation checks derived from it: over HTTP against a real server (SQLite, then
PostgreSQL), and the child process that describes the tasks, failing in each way it can."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from backend.services.tasks import TaskCatalog, TasksUnavailable, describe_tasks
from tests.backend.conftest import BUTTON_XML, REPO_ROOT, Server, free_port, running_server, server_env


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
    assert list(tasks) == ["choice_reaction", "device", "pointing", "remote_driving", "tracking"]
    for task in tasks.values():
        assert task["parameters"]["type"] == task["job_parameters"]["type"] == "object"
        assert task["parameters"]["properties"] and task["env_id"].startswith("sim/")
    pointing = tasks["pointing"]
    assert pointing["variants"] == ["random", "iso", "device"] and pointing["takes_devices"] is True
    dwell = pointing["job_parameters"]["properties"]["dwell_time_s"]
    assert (dwell["type"], dwell["exclusiveMinimum"], dwell["maximum"], dwell["default"]) == ("number", 0, 10, 0.5)
    assert (tasks["tracking"]["variants"], tasks["tracking"]["takes_devices"]) == ([], False)
    assert answer.json() == sim_tasks()


def test_a_job_parameter_out_of_its_range_is_422_naming_it_and_the_rule(server: Server) -> None:
    token = server.create_user("ranges")
    bad = {
        "dwell_time_s": (0, "0 is less than or equal to the minimum of 0"),
        "targets_per_episode": (1001, "1001 is greater than the maximum of 1000"),
        "iso_target_count": (2.5, "2.5 is not of type 'integer'"),
        "plane_depth_m": (0.1, "not a parameter an evaluation may set; those are: target_radius_min_m, "),
    }
    with server.client(token) as client:
        answers = {
            name: client.post(
                "/api/v1/jobs",
                json={"kind": "evaluate", "task": {"user": "shipped:pointing", "task_params": {name: value}}},
            )
            for name, (value, _) in bad.items()
        }
        # The user's own minimum radius (0.01) is above this maximum.
        crossed = client.post(
            "/api/v1/jobs",
            json={
                "kind": "evaluate",
                "task": {"user": "shipped:pointing", "task_params": {"target_radius_max_m": 0.005}},
            },
        )
        grid = client.post(
            "/api/v1/jobs", json={"kind": "evaluate", "task": {"user": "shipped:pointing", "variant": "grid"}}
        )
        queued = client.get("/api/v1/jobs").json()["total"]
    for name, (value, message) in bad.items():
        assert answers[name].status_code == 422, answers[name].text
        (error,) = answers[name].json()["detail"]
        assert error["loc"] == ["body", "evaluate", "task", "task_params", name]
        assert error["msg"].startswith(message) and error["input"] == value
    assert crossed.status_code == 422
    (crossing,) = crossed.json()["detail"]
    assert crossing["loc"][-2:] == ["task_params", "target_radius_max_m"]
    assert crossing["msg"] == "target_radius_min_m must not exceed target_radius_max_m (0.01 > 0.005)"
    assert grid.status_code == 422
    assert grid.json()["detail"][0]["msg"] == "must be one of the pointing task's variants: random, iso, device"
    assert queued == 0


def test_an_evaluation_stores_the_tasks_default_placement_and_whole_numbers(server: Server) -> None:
    token = server.create_user("placer")
    pointing = next(task for task in sim_tasks()["tasks"] if task["name"] == "pointing")["parameters"]["properties"]
    with server.client(token) as client:
        device = client.post("/api/v1/devices", files={"file": ("button.xml", BUTTON_XML, "text/xml")}).json()
        task = {"user": "shipped:pointing", "device": {"id": device["id"]}, "task_params": {"targets_per_episode": 3.0}}
        submitted = client.post("/api/v1/jobs", json={"kind": "evaluate", "task": task})
        assert submitted.status_code == 202, submitted.text
        client.post(f"/api/v1/jobs/{submitted.json()['id']}/cancel")
    config = submitted.json()["config"]
    assert config["device"]["position_m"] == pointing["device_position_m"]["default"]
    assert config["device"]["euler_deg"] == pointing["device_euler_deg"]["default"]
    assert config["task_params"] == {"targets_per_episode": 3}
    assert isinstance(config["task_params"]["targets_per_episode"], int)


def test_a_device_placement_out_of_the_tasks_bounds_is_422(server: Server) -> None:
    token = server.create_user("reacher")
    with server.client(token) as client:
        device = client.post("/api/v1/devices", files={"file": ("button.xml", BUTTON_XML, "text/xml")}).json()
        task = {"user": "shipped:pointing", "device": {"id": device["id"], "euler_deg": [0, 400, 0]}}
        answer = client.post("/api/v1/jobs", json={"kind": "evaluate", "task": task})
    assert answer.status_code == 422
    (error,) = answer.json()["detail"]
    assert (
        error["loc"][-3:] == ["device", "euler_deg", 1] and error["msg"] == "400.0 is greater than the maximum of 360"
    )


def test_the_tasks_are_described_once_and_a_failure_is_asked_again(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    code = (
        f"import pathlib, subprocess, sys; p = pathlib.Path({str(runs)!r}); p.write_text(p.read_text() + 'x') "
        "if p.exists() else p.write_text('x'); sys.stdout.write(subprocess.check_output([sys.executable, '-m', "
        "'sim.tasks'], text=True))"
    )
    catalog = TaskCatalog(timeout_s=60, command=python(code))
    assert catalog.task("pointing") is not None and catalog.task("nonesuch") is None
    assert [task.name for task in catalog.describe().tasks][2] == "pointing"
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


def test_without_the_tasks_listing_and_evaluating_answer_503_in_one_line(tmp_path: Path) -> None:
    # No child process describes the tasks within a millisecond.
    env = {**server_env(tmp_path / "data", None, free_port()), "TASK_DESCRIBE_TIMEOUT_S": "0.001"}
    with running_server(env, tmp_path / "server.log") as server:
        token = server.create_user("hurried")
        with server.client(token) as client:
            listed = client.get("/api/v1/tasks")
            evaluated = client.post("/api/v1/jobs", json={"kind": "evaluate", "task": {"user": "shipped:pointing"}})
            queued = client.get("/api/v1/jobs").json()["total"]
    assert listed.status_code == evaluated.status_code == 503
    assert listed.json() == {"detail": "the task descriptions did not come within 0.001 s; try again later"}
    assert evaluated.json() == {"detail": "the task descriptions did not come within 0.001 s; nothing was queued"}
    assert queued == 0
