"""Evaluating the shipped user on a designer's device: placement checks at submit, the whole flow through a real
worker (targets at the device's sites, progress by episode, reports), and cancelling a running evaluation."""

from __future__ import annotations

import csv
import io
import time
import uuid
import zipfile
from typing import Any

import mujoco
import numpy as np
import pytest

from sim.body import landmarks
from tests.sim.test_pointing import PANEL_XML
from tests.worker.conftest import Stack

PLACEMENT = {"position_m": [0.5, -0.1, 0.05], "euler_deg": [0, 0, 0]}
#: The panel's target sites in the device's frame, and their radii.
SITES = {"target_play": ([-0.02, 0.08, 0.05], 0.04), "target_stop": ([-0.02, -0.08, -0.05], 0.07)}


def panel_zip() -> bytes:
    """The panel as a bundle whose dial is a mesh in a sub-folder."""
    vertices = np.array([[0, 0, 0], [0.02, 0, 0], [0, 0.02, 0], [0, 0, 0.02]], dtype=np.float32)
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    stl = bytearray(80) + len(faces).to_bytes(4, "little")
    for face in faces:
        stl += np.zeros(3, np.float32).tobytes() + vertices[list(face)].tobytes() + b"\0\0"
    xml = PANEL_XML.replace('<geom type="sphere" size="0.02"/>', '<geom type="mesh" mesh="knob"/>').replace(
        "<worldbody>", '<asset><mesh name="knob" file="knob.stl"/></asset>\n  <worldbody>', 1
    )
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as bundle:
        bundle.writestr("panel.xml", xml)
        bundle.writestr("meshes/knob.stl", bytes(stl))
    return buffer.getvalue()


def upload(stack: Stack, token: str, name: str, data: bytes) -> dict[str, Any]:
    with stack.server.client(token) as client:
        response = client.post("/api/v1/devices", files={"file": (name, data)})
    assert response.status_code == 201, response.text
    device: dict[str, Any] = response.json()
    return device


@pytest.fixture(scope="module")
def panel(stack: Stack) -> dict[str, Any]:
    return upload(stack, stack.alice, "panel.zip", panel_zip())


def evaluation(device_id: str, **placement: Any) -> dict[str, Any]:
    return {"user": "shipped:pointing", "episodes": 2, "rate_hz": 20, "device": {"id": device_id, **placement}}


def test_placements_that_cannot_run_are_refused_and_nothing_is_queued(stack: Stack, panel: dict[str, Any]) -> None:
    plain = upload(stack, stack.alice, "plain.xml", PANEL_XML.replace('name="target_', 'name="key_').encode())
    bobs = upload(stack, stack.bob, "panel.xml", PANEL_XML.encode())
    unknown = str(uuid.uuid4())
    refused = {
        "unknown device": (evaluation(unknown), f"no device {unknown} in your account"),
        "another user's device": (evaluation(bobs["id"]), f"no device {bobs['id']} in your account"),
        "missing site": (
            evaluation(panel["id"], target_sites=["target_play", "nope"]),
            f"device {panel['id']} has no site 'nope'; its sites: target_play, target_stop, logo",
        ),
        "no target sites": (evaluation(plain["id"]), f"device {plain['id']} has no site named target*"),
    }
    with stack.server.client(stack.alice) as client:
        before = client.get("/api/v1/jobs").json()["total"]
        for case, (task, detail) in refused.items():
            response = client.post("/api/v1/jobs", json={"kind": "evaluate", "task": task})
            assert response.status_code == 422, case
            assert response.json()["detail"].startswith(detail), (case, response.json())
        malformed = [
            ({**evaluation(panel["id"]), "device": {"id": panel["id"], "position_m": [3, 0, 0]}}, "position_m"),
            ({**evaluation(panel["id"]), "device": {"id": panel["id"], "euler_deg": [0, 0]}}, "euler_deg"),
            ({**evaluation(panel["id"]), "device": {"id": panel["id"], "target_sites": []}}, "target_sites"),
            ({**evaluation(panel["id"]), "device": {"id": panel["id"], "scale": 2}}, "scale"),
        ]
        for task, where in malformed:
            response = client.post("/api/v1/jobs", json={"kind": "evaluate", "task": task})
            assert response.status_code == 422 and where in str(response.json()["detail"][0]["loc"]), task
        no_device = client.post("/api/v1/jobs", json={"kind": "evaluate", "task": {"user": "shipped:pointing",
                                                                                    "variant": "device"}})  # fmt: skip
        assert no_device.status_code == 422
        assert "variant 'device' takes its targets from a device" in no_device.json()["detail"][0]["msg"]
        assert client.get("/api/v1/jobs").json()["total"] == before


@pytest.mark.slow
def test_the_shipped_user_points_at_the_device_sites_and_the_reports_show_it(
    stack: Stack, panel: dict[str, Any]
) -> None:
    job = stack.submit(stack.alice, "evaluate", evaluation(panel["id"], **PLACEMENT))
    assert job["device_id"] == panel["id"]
    done = stack.wait_until_finished(stack.alice, job["id"], timeout_s=180)
    assert done["status"] == "succeeded", done
    assert (done["progress"]["episodes_done"], done["progress"]["total_episodes"]) == (2, 2)
    assert done["progress"]["eta_s"] == 0

    with stack.server.client(stack.alice) as client:
        summary = client.get(f"/api/v1/jobs/{job['id']}/summary").json()
        trials = list(csv.DictReader(io.StringIO(client.get(f"/api/v1/jobs/{job['id']}/trials.csv").text)))
        pdf = client.get(f"/api/v1/jobs/{job['id']}/report.pdf")
        html = client.get(f"/api/v1/jobs/{job['id']}/report.html").text
        # The results keep their own copy of the device: deleting the upload leaves them whole.
        assert client.delete(f"/api/v1/devices/{panel['id']}").status_code == 204
        assert client.get(f"/api/v1/jobs/{job['id']}/trials.csv").status_code == 200
    assert summary["variant"] == "device" and summary["task_params"]["device_path"] == "device.zip"
    assert summary["trials"] == len(trials) == 2 * 4  # two episodes of the shipped user's 4 targets
    origin = landmarks().shoulder + np.array(PLACEMENT["position_m"])
    expected = {tuple(np.round(origin + np.array(local), 6)): 2 * radius for local, radius in SITES.values()}
    for row in trials:
        target = tuple(np.round([float(row[f"target_{axis}"]) for axis in "xyz"], 6))
        assert float(row["width_m"]) == pytest.approx(expected[target])
    assert pdf.status_code == 200 and pdf.content.startswith(b"%PDF")
    assert "device.zip" in html and "data:image/png;base64," in html  # the config and the device preview
    results = stack.server.artifacts_dir / "jobs" / job["id"] / "results"
    model = mujoco.MjModel.from_binary_path(str(results / "model.mjb"))
    assert model.mesh("pointing/device/knob").id >= 0


@pytest.mark.slow
def test_a_running_evaluation_stops_within_seconds_when_cancelled(stack: Stack) -> None:
    # Episodes of 100 trials that cannot hit (a 10 s dwell) and last up to 60 s each: hours an episode, so
    # only a stop between steps ends it soon.
    long_episodes = {"dwell_time_s": 10, "trial_timeout_s": 60, "targets_per_episode": 100}
    task = {"user": "shipped:pointing", "episodes": 5, "rate_hz": 20, "task_params": long_episodes}
    job = stack.submit(stack.alice, "evaluate", task)
    stack.wait_for(stack.alice, job["id"], lambda job: job["status"] == "running", timeout_s=120)
    time.sleep(3)  # well into the first episode
    with stack.server.client(stack.alice) as client:
        assert client.post(f"/api/v1/jobs/{job['id']}/cancel").json()["status"] == "cancelling"
    cancelled_at = time.monotonic()
    final = stack.wait_for(stack.alice, job["id"], lambda job: job["status"] != "cancelling", timeout_s=30)
    stopped_after_s = time.monotonic() - cancelled_at
    assert final["status"] == "cancelled" and final["error"] is None and final["finished_at"] is not None
    assert final["progress"]["episodes_done"] == 0  # stopped inside its first episode
    assert stopped_after_s < 10


def test_an_evaluation_can_change_the_task_parameters_the_user_was_trained_with(stack: Stack) -> None:
    params = {"targets_per_episode": 3, "dwell_time_s": 0.2, "target_radius_min_m": 0.1, "target_radius_max_m": 0.12}
    job = stack.submit(stack.alice, "evaluate", {"user": "shipped:pointing", "episodes": 2, "rate_hz": 20,
                                                 "task_params": params})  # fmt: skip
    assert job["config"]["task_params"] == params  # only what the request changes
    done = stack.wait_until_finished(stack.alice, job["id"], timeout_s=120)
    assert done["status"] == "succeeded", done
    with stack.server.client(stack.alice) as client:
        summary = client.get(f"/api/v1/jobs/{job['id']}/summary").json()
        trials = list(csv.DictReader(io.StringIO(client.get(f"/api/v1/jobs/{job['id']}/trials.csv").text)))
        refused = [
            client.post(
                "/api/v1/jobs", json={"kind": "evaluate", "task": {"user": "shipped:pointing", "task_params": bad}}
            )
            for bad in ({"target_radius_min_m": 0.2, "target_radius_max_m": 0.1}, {"dwell": 1}, {"dwell_time_s": 0})
        ]
    assert len(trials) == 6 and all(0.2 <= float(row["width_m"]) <= 0.24 for row in trials)
    assert {k: summary["task_params"][k] for k in params} == params
    assert [response.status_code for response in refused] == [422, 422, 422]
    assert "target_radius_min_m must not exceed target_radius_max_m" in refused[0].json()["detail"][0]["msg"]
