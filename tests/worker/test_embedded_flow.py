"""The whole flow on the embedded defaults (SQLite database and broker, no Redis or PostgreSQL), as one user.

Create a user, upload a device, train a user briefly, evaluate it, download its summary and trials.
"""

from __future__ import annotations

import csv
import io

import pytest

from tests.backend.conftest import BUTTON_XML
from tests.worker.conftest import TINY_TRAINING, Stack
from tests.worker.test_jobs import TINY_EVALUATION, TRIAL_COLUMNS


@pytest.mark.slow
def test_a_new_user_uploads_trains_evaluates_and_downloads_the_results(stack: Stack) -> None:
    token = stack.server.create_user("carol")
    with stack.server.client(token) as client:
        uploaded = client.post("/api/v1/devices", files={"file": ("button.xml", BUTTON_XML)})
        assert uploaded.status_code == 201, uploaded.text
        device = uploaded.json()
        assert (device["name"], device["summary"]["sites"]) == ("button", ["target", "rim"])
        assert [listed["id"] for listed in client.get("/api/v1/devices").json()] == [device["id"]]

    trained = stack.wait_until_finished(token, stack.submit(token, "train", TINY_TRAINING)["id"])
    assert trained["status"] == "succeeded", trained
    evaluation = stack.submit(token, "evaluate", {"user": trained["id"], **TINY_EVALUATION})
    assert evaluation["status"] == "queued"
    evaluated = stack.wait_until_finished(token, evaluation["id"])
    assert evaluated["status"] == "succeeded", evaluated
    assert evaluated["started_at"] <= evaluated["finished_at"]

    with stack.server.client(token) as client:
        summary = client.get(f"/api/v1/jobs/{evaluation['id']}/summary")
        trials = client.get(f"/api/v1/jobs/{evaluation['id']}/trials.csv")
        listed = client.get("/api/v1/jobs").json()
    assert summary.status_code == 200 and trials.status_code == 200
    results = summary.json()
    assert (results["episodes"], results["rate_hz"], results["variant"]) == (2, 20, "random")
    rows = list(csv.DictReader(io.StringIO(trials.text)))
    assert list(rows[0]) == TRIAL_COLUMNS
    assert len(rows) == results["trials"] > 0
    assert {row["episode"] for row in rows} <= {"0", "1"}
    assert results["success_rate"] == pytest.approx(sum(int(row["hit"]) for row in rows) / len(rows))
    assert [job["id"] for job in listed["items"]] == [evaluation["id"], trained["id"]]
