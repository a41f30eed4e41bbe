"""Design studies over HTTP with a real worker: a grid of placements fans out into evaluation jobs and ends
compared (analysis, report, tidy trials); bad conditions are refused at submission naming the condition; a
condition that fails fails alone; cancel stops them all."""

from __future__ import annotations

import csv
import io
import time
import uuid
from collections.abc import Callable
from html import escape as html_escape
from typing import Any

import pandas as pd
import pytest

from tests.sim.test_pointing import PANEL_XML
from tests.worker.conftest import Stack
from tests.worker.test_device_evaluation import upload

ENDED = {"succeeded", "failed", "cancelled"}


def study_request(device_id: str, **changes: Any) -> dict[str, Any]:
    return {
        "name": "panel placement",
        "user": "shipped:pointing",
        "episodes": 2,
        "seed": 5,
        "rate_hz": 20,
        "task_params": {"targets_per_episode": 3},
        "device": {"id": device_id, "position_m": [0.5, -0.1, 0.05], "euler_deg": [0, 0, 0]},
        **changes,
    }


def submit(stack: Stack, token: str, study: dict[str, Any]) -> dict[str, Any]:
    with stack.server.client(token) as client:
        response = client.post("/api/v1/studies", json=study)
    assert response.status_code == 202, response.text
    submitted: dict[str, Any] = response.json()
    return submitted


def read(stack: Stack, token: str, study_id: str) -> dict[str, Any]:
    with stack.server.client(token) as client:
        response = client.get(f"/api/v1/studies/{study_id}")
    assert response.status_code == 200, response.text
    study: dict[str, Any] = response.json()
    return study


def wait_for(
    stack: Stack, token: str, study_id: str, done: Callable[[dict[str, Any]], bool], timeout_s: float = 240
) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while not done(study := read(stack, token, study_id)):
        if time.monotonic() > deadline:
            log = stack.worker.log_path.read_text()[-6000:]
            pytest.fail(f"study {study_id} did not get there in {timeout_s:g} s: {study}\nworker log:\n{log}")
        time.sleep(0.5)
    return study


@pytest.fixture(scope="module")
def panel(stack: Stack) -> dict[str, Any]:
    return upload(stack, stack.alice, "panel.xml", PANEL_XML.encode())


@pytest.mark.slow
def test_a_grid_of_placements_runs_as_evaluation_jobs_and_ends_compared(stack: Stack, panel: dict[str, Any]) -> None:
    grid = {"device.position_m.forward": [0.45, 0.55], "device.euler_deg.y": [0, 30]}
    study = submit(stack, stack.alice, study_request(panel["id"], grid=grid))
    assert study["status"] in ("queued", "running")
    names = [condition["name"] for condition in study["conditions"]]
    assert names == ["forward=0.45 y=0", "forward=0.45 y=30", "forward=0.55 y=0", "forward=0.55 y=30"]
    # Each condition is an evaluation job of its own, with the study's seed, pointing at the study.
    for condition in study["conditions"]:
        job = condition["job"]
        assert (job["kind"], job["parent_id"], job["condition"]) == ("evaluate", study["id"], condition["name"])
        assert job["config"]["seed"] == 5
    last = study["conditions"][-1]
    assert last["job"]["config"]["device"]["position_m"] == [0.55, -0.1, 0.05]
    assert last["job"]["config"]["device"]["euler_deg"] == [0, 30, 0]
    assert last["parameters"] == {"device.position_m.forward": 0.55, "device.euler_deg.y": 30}

    done = wait_for(stack, stack.alice, study["id"], lambda s: s["status"] in ENDED)
    assert done["status"] == "succeeded", done
    assert {c["job"]["status"] for c in done["conditions"]} == {"succeeded"}
    assert set(done["results"]) >= {"analysis", "report.html", "report.pdf", "trials.csv", "trials.parquet"}
    with stack.server.client(stack.alice) as client:
        analysis = client.get(f"/api/v1/studies/{study['id']}/results/analysis").json()
        html = client.get(f"/api/v1/studies/{study['id']}/results/report.html").text
        pdf = client.get(f"/api/v1/studies/{study['id']}/results/report.pdf").content
        tidy = client.get(f"/api/v1/studies/{study['id']}/results/trials.csv").text
        parquet = client.get(f"/api/v1/studies/{study['id']}/results/trials.parquet").content
        plots = [name for name in done["results"] if name.startswith("plots/")]
        assert plots, done["results"]
        plot = client.get(f"/api/v1/studies/{study['id']}/results/{plots[0]}")
        assert plot.status_code == 200 and plot.text.lstrip().startswith(("<?xml", "<svg"))
        missing = client.get(f"/api/v1/studies/{study['id']}/results/nope.txt")
        assert missing.status_code == 404 and "results: analysis" in missing.json()["detail"]
    # Six pairs of four conditions, each with a sentence; every condition's trials, with its name.
    trial_time = [c["metrics"]["trial_time_s"] for c in analysis["comparisons"]]
    assert len(trial_time) == 6 and all(c["sentence"] and c["pairs"] == 2 * 3 for c in trial_time)
    assert html_escape(trial_time[0]["sentence"]) in html
    assert pdf.startswith(b"%PDF")
    rows = list(csv.DictReader(io.StringIO(tidy)))
    assert len(rows) == 4 * 2 * 3
    assert {row["condition"] for row in rows} == set(names)
    table = pd.read_parquet(io.BytesIO(parquet))
    assert len(table) == len(rows) and set(table["condition"]) == set(names)
    assert analysis["grid"] is not None
    # The conditions' trials are the study's: the same targets for the same seed where the layouts match.
    forward = {row["condition"]: row for row in rows if row["trial"] == "0" and row["episode"] == "0"}
    assert forward["forward=0.45 y=0"]["target_x"] != forward["forward=0.55 y=0"]["target_x"]


def test_a_bad_condition_is_refused_naming_it_and_nothing_is_queued(stack: Stack, panel: dict[str, Any]) -> None:
    plain = upload(stack, stack.alice, "plain.xml", PANEL_XML.replace('name="target_', 'name="key_').encode())
    bobs = upload(stack, stack.bob, "panel.xml", PANEL_XML.encode())
    conditions = [{"name": "near"}]
    refused = {
        "no target sites": ({"name": "plain", "device": {"id": plain["id"]}}, "conditions[1] ('plain'): device"),
        "out of reach": (
            {"name": "far", "device": {"position_m": [1.5, -0.1, 0.05]}},
            "conditions[1] ('far'): device",
        ),
        "another user's device": (
            {"name": "bobs", "device": {"id": bobs["id"]}},
            f"conditions[1] ('bobs'): no device {bobs['id']} in your account",
        ),
    }
    with stack.server.client(stack.alice) as client:
        before = client.get("/api/v1/jobs").json()["total"]
        for case, (condition, detail) in refused.items():
            response = client.post(
                "/api/v1/studies", json=study_request(panel["id"], conditions=[*conditions, condition])
            )
            assert response.status_code == 422, (case, response.text)
            assert response.json()["detail"].startswith(detail), (case, response.json())
        far_away = {"name": "far", "device": {"position_m": [1.5, -0.1, 0.05]}}
        far = client.post("/api/v1/studies", json=study_request(panel["id"], conditions=[*conditions, far_away]))
        assert "is out of reach: its nearest point is" in far.json()["detail"]
        malformed = client.post("/api/v1/studies", json=study_request(panel["id"], grid={"device.colour": [1, 2]}))
        assert malformed.status_code == 422 and "grid" in str(malformed.json()["detail"])
        single = client.post("/api/v1/studies", json=study_request(panel["id"], conditions=conditions))
        assert single.status_code == 422 and "at least two conditions" in single.json()["detail"]
        paths = client.post("/api/v1/studies", json=study_request(panel["id"], conditions=[
            {"name": "a"}, {"name": "b", "task_params": {"device_path": "/etc/hostname"}}]))  # fmt: skip
        assert paths.status_code == 422 and "the API takes no server paths" in paths.json()["detail"]
        assert client.get("/api/v1/jobs").json()["total"] == before
        unknown = client.get(f"/api/v1/studies/{uuid.uuid4()}")
        assert unknown.status_code == 404


@pytest.mark.slow
def test_a_condition_that_fails_fails_alone_and_cancel_stops_the_rest(stack: Stack, panel: dict[str, Any]) -> None:
    doomed = upload(stack, stack.alice, "doomed.xml", PANEL_XML.encode())
    # Last in the group, so that the one worker takes it after the deletion below.
    conditions = [{"name": "first"}, {"name": "last"}, {"name": "doomed", "device": {"id": doomed["id"]}}]
    study = submit(stack, stack.alice, study_request(panel["id"], conditions=conditions, baseline="first"))
    with stack.server.client(stack.alice) as client:
        # Deleted before a worker gets to it: that condition cannot run, the others can.
        assert client.delete(f"/api/v1/devices/{doomed['id']}").status_code == 204
    done = wait_for(stack, stack.alice, study["id"], lambda s: s["status"] in ENDED)
    assert done["status"] == "succeeded", done
    states = {c["name"]: c["job"]["status"] for c in done["conditions"]}
    assert states == {"first": "succeeded", "doomed": "failed", "last": "succeeded"}
    with stack.server.client(stack.alice) as client:
        analysis = client.get(f"/api/v1/studies/{study['id']}/results/analysis").json()
    assert list(analysis["failed_conditions"]) == ["doomed"]
    assert "deleted after the job was submitted" in analysis["failed_conditions"]["doomed"]
    assert {(c["a"], c["b"]) for c in analysis["comparisons"]} == {("first", "last")}

    long = submit(stack, stack.alice, study_request(panel["id"], episodes=50, conditions=conditions[:2]))
    wait_for(stack, stack.alice, long["id"], lambda s: s["status"] == "running", timeout_s=60)
    with stack.server.client(stack.alice) as client:
        cancelled = client.post(f"/api/v1/studies/{long['id']}/cancel")
        assert cancelled.status_code == 200, cancelled.text
        assert cancelled.json()["status"] in ("cancelled", "cancelling")
        ended = wait_for(stack, stack.alice, long["id"], lambda s: s["status"] == "cancelled", timeout_s=60)
        assert {c["job"]["status"] for c in ended["conditions"]} == {"cancelled"}
        # As for a job: cancelling again changes nothing; a study that succeeded cannot be cancelled.
        again = client.post(f"/api/v1/studies/{long['id']}/cancel")
        assert again.status_code == 200 and again.json()["status"] == "cancelled"
        assert client.post(f"/api/v1/studies/{study['id']}/cancel").status_code == 409
        unready = client.get(f"/api/v1/studies/{long['id']}/results/analysis")
        assert unready.status_code == 409 and "cancelled" in unready.json()["detail"]


@pytest.mark.slow
def test_the_power_estimate_uses_a_pilots_between_episode_variance(stack: Stack) -> None:
    # Random targets: on the panel's two sites every deterministic episode would be the same.
    evaluation = {"user": "shipped:pointing", "episodes": 4, "rate_hz": 20, "task_params": {"targets_per_episode": 3}}
    pilot = stack.submit(stack.alice, "evaluate", evaluation)
    assert stack.wait_until_finished(stack.alice, pilot["id"], timeout_s=180)["status"] == "succeeded"
    with stack.server.client(stack.alice) as client:
        query = {"pilot": pilot["id"], "difference_ms": 100}
        small = client.get("/api/v1/studies/power", params=query)
        assert small.status_code == 200, small.text
        large_response = client.get("/api/v1/studies/power", params={**query, "difference_ms": 400})
        assert large_response.status_code == 200, large_response.text
        estimate, large = small.json(), large_response.json()
        assert estimate["pilot_episodes"] == 4 and estimate["sd_s"] > 0
        # A smaller difference needs more episodes; the sentence says how many.
        assert estimate["episodes"] >= large["episodes"] >= 2
        assert f"needs {estimate['episodes']} episodes per condition" in estimate["sentence"]
        bobs = client.get("/api/v1/studies/power", params=query, headers={"Authorization": f"Bearer {stack.bob}"})
        assert bobs.status_code == 422 and "no evaluation job" in bobs.json()["detail"]
        zero = client.get("/api/v1/studies/power", params={**query, "difference_ms": 0})
        assert zero.status_code == 422
