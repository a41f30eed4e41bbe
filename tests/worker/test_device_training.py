"""Training a user on a designer's device over HTTP: a panel written in the test uploaded, a training job on it
from a shipped user through a real worker, the trained user evaluated on its device by default, and the
requests that cannot run refused with nothing queued."""

from __future__ import annotations

import csv
import io
import uuid
from typing import Any

from tests.sim import device_models
from tests.worker.conftest import Stack
from tests.worker.test_device_evaluation import upload

PLACEMENT = {"position_m": [0.5, -0.1, -0.15]}


def device_training(total_steps: int) -> dict[str, Any]:
    """Choice reaction on the device, started from the shipped user (its observation, so its weights carry over)."""
    return {
        "task": "device",
        "task_params": {"goal": "choice_reaction", "trials_per_episode": 4},
        "perception": {"tactile": True, "target": True, "target_relative_to": "fingertip"},
        "ppo": {"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1},
        "training": {"total_steps": total_steps, "checkpoint_every_steps": 128, "init_from": "shipped:choice_reaction"},
    }


def submit(stack: Stack, token: str, body: dict[str, Any]):
    with stack.server.client(token) as client:
        return client.post("/api/v1/jobs", json=body)


def test_a_training_on_another_users_device_or_one_without_elements_is_refused(stack: Stack) -> None:
    bobs = upload(stack, stack.bob, "panel.xml", device_models.button_panel().encode())
    scenery = upload(stack, stack.alice, "box.xml", b'<mujoco><worldbody><geom type="box" size="0.1 0.1 0.1"/>'
                     b"</worldbody></mujoco>")  # fmt: skip
    own = upload(stack, stack.alice, "panel.xml", device_models.button_panel().encode())
    unknown = str(uuid.uuid4())
    cases = {
        "another user's device": ({"id": bobs["id"]}, device_training(128), f"no device {bobs['id']} in your account"),
        "an unknown device": ({"id": unknown}, device_training(128), f"no device {unknown} in your account"),
        "no elements": ({"id": scenery["id"]}, device_training(128), f"device {scenery['id']} has no interactive"),
        "a task without devices": ({"id": own["id"]}, {"task": "tracking"}, "the tracking task takes no device"),
        "out of reach": ({"id": own["id"], "position_m": [1.5, 0, 0]}, device_training(128), "device "),
        "a goal its elements cannot do": (
            {"id": own["id"]},
            {**device_training(128), "task_params": {"goal": "set_value"}},
            "",
        ),
    }
    with stack.server.client(stack.alice) as client:
        before = client.get("/api/v1/jobs").json()["total"]
    for case, (device, task, detail) in cases.items():
        response = submit(stack, stack.alice, {"kind": "train", "task": task, "device": device})
        if case == "a goal its elements cannot do":
            # The config is sound; the worker finds at build time that the panel has no slider, and says so.
            assert response.status_code == 202, response.text
            job = stack.wait_until_finished(stack.alice, response.json()["id"])
            assert job["status"] == "failed" and "goal 'set_value' needs a slider or knob or switch" in job["error"]
            before += 1
            continue
        assert response.status_code == 422, (case, response.text)
        assert response.json()["detail"].startswith(detail), (case, response.json())
    # A path in the request is refused as ever: the device is named by its id.
    sneaky = {**device_training(128), "task_params": {"device_path": "/etc/passwd"}}
    assert submit(stack, stack.alice, {"kind": "train", "task": sneaky}).status_code == 422
    with stack.server.client(stack.alice) as client:
        assert client.get("/api/v1/jobs").json()["total"] == before


def test_a_user_trained_on_an_uploaded_panel_is_evaluated_on_it(stack: Stack) -> None:
    panel = upload(stack, stack.alice, "panel.xml", device_models.button_panel().encode())
    assert [e["kind"] for e in panel["summary"]["elements"]] == ["button"] * 4 + ["display"]
    response = submit(stack, stack.alice, {"kind": "train", "task": device_training(256),
                                           "device": {"id": panel["id"], **PLACEMENT}})  # fmt: skip
    assert response.status_code == 202, response.text
    trained = stack.wait_until_finished(stack.alice, response.json()["id"], timeout_s=240)
    assert trained["status"] == "succeeded", trained
    assert trained["device_id"] == panel["id"] and trained["progress"]["steps_done"] >= 256
    params = trained["config"]["task_params"]
    assert params["device_position_m"] == PLACEMENT["position_m"] and "device_path" not in params
    run_dir = stack.run_dir(trained["id"])
    assert (run_dir / "device.xml").read_text() == device_models.button_panel()
    # Evaluated without naming a device: the one it was trained on, placed as it was.
    evaluation = stack.submit(stack.alice, "evaluate", {"user": trained["id"], "episodes": 2, "seed": 7})
    assert evaluation["device_id"] == panel["id"]
    assert evaluation["config"]["device"]["position_m"] == PLACEMENT["position_m"]
    ended = stack.wait_until_finished(stack.alice, evaluation["id"], timeout_s=240)
    assert ended["status"] == "succeeded", ended
    with stack.server.client(stack.alice) as client:
        summary = client.get(f"/api/v1/jobs/{ended['id']}/summary").json()
        trials = client.get(f"/api/v1/jobs/{ended['id']}/trials.csv").text
    assert summary["goal"] == "choice_reaction" and summary["trials"] == 8
    assert summary["buttons"] == ["button_0", "button_1", "button_2", "button_3"]
    rows = list(csv.DictReader(io.StringIO(trials)))
    assert len(rows) == 8 and {row["element"] for row in rows} <= set(summary["buttons"])
    assert all(row["error"] in ("", "wrong_element", "missed") for row in rows)
    assert sum(int(row["correct"]) for row in rows) == round(summary["success_rate"] * 8)
