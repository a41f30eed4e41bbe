"""The hardening findings over HTTP against a real server (SQLite, then PostgreSQL): tokens that only look
right, server paths in a job's config, numbers JSON should not carry, floods and huge bodies."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from tests.backend.conftest import BUTTON_XML, Server, stored_files

NO_DEVICE = "00000000-0000-0000-0000-000000000000"


def _post_raw(client: httpx.Client, body: str) -> httpx.Response:
    """A JSON body as written, NaN and Infinity included (JSON has neither; Python's parser reads both)."""
    return client.post("/api/v1/jobs", content=body.encode(), headers={"content-type": "application/json"})


@pytest.mark.parametrize("forge", ["last character changed", "clear prefix and anything"])
def test_a_token_that_only_resembles_a_real_one_is_401(server: Server, forge: str) -> None:
    token = server.create_user(f"victim-{forge.split()[0]}")
    if forge == "last character changed":
        forged = token[:-1] + ("A" if token[-1] != "A" else "B")
    else:
        forged = token[:8] + "x" * (len(token) - 8)
    with server.client(token) as client:
        assert client.get("/api/v1/me").status_code == 200
    with server.client(forged) as client:
        assert client.get("/api/v1/me").status_code == 401
        assert client.get("/api/v1/jobs").status_code == 401


def test_a_path_in_a_training_config_is_refused_without_saying_where_or_whether(server: Server, alice: str) -> None:
    with server.client(alice) as client:
        uploaded = client.post("/api/v1/devices", files={"file": ("button.xml", BUTTON_XML, "text/xml")})
        assert uploaded.status_code == 201, uploaded.text
        existing = sorted(stored_files(server))[0]
        answers = {}
        for path in (str(existing), "/etc/hostname", "/no/such/file.xml"):
            task = {"task_params": {"device_path": path}, "training": {"total_steps": 1000}}
            answers[path] = client.post("/api/v1/jobs", json={"kind": "train", "task": task})
        by_folder = client.post(
            "/api/v1/jobs", json={"kind": "train", "task": {"training": {"init_from": str(existing.parent)}}}
        )
    details = {response.json()["detail"] for response in answers.values()}
    assert all(response.status_code == 422 for response in answers.values())
    # The same words whatever the path: nothing tells whether a file exists, nor where the server keeps them.
    assert details == {
        "task.task_params.device_path: the API takes no server paths; name a device by its id (an evaluation's "
        "task.device.id) and a starting user as 'shipped:<name>' or a training job's id"
    }
    assert by_folder.status_code == 422
    assert str(server.data_dir) not in by_folder.text and "name a shipped user as 'shipped:<name>'" in by_folder.text


@pytest.mark.parametrize(
    "body",
    [
        '{"kind": "evaluate", "task": {"user": "shipped:pointing", "rate_hz": NaN}}',
        '{"kind": "evaluate", "task": {"user": "shipped:pointing", "task_params": {"dwell_time_s": Infinity}}}',
        '{"kind": "evaluate", "task": {"user": "shipped:pointing", "device": {"id": "'
        + NO_DEVICE
        + '", "position_m": [NaN, 0, 0]}}}',
        '{"kind": "train", "task": {"ppo": {"learning_rate": NaN}}}',
        '{"kind": "train", "task": {"curriculum": [{"step": 0, "task_params": {"dwell_time_s": -Infinity}}]}}',
    ],
)
def test_nan_and_infinity_are_422(server: Server, alice: str, body: str) -> None:
    with server.client(alice) as client:
        response = _post_raw(client, body)
    assert response.status_code == 422, response.text
    assert "finite number" in json.dumps(response.json()["detail"])


def _resident_bytes(pid: int) -> int:
    """The process's resident memory, from /proc."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise AssertionError(f"no VmRSS for process {pid}")


@pytest.mark.parametrize("framing", ["content-length", "chunked"])
def test_a_50_mb_json_body_is_413_before_it_is_read(server: Server, alice: str, framing: str) -> None:
    size = 50 * 2**20
    chunk = b'{"kind": "evaluate", "task": {"user": "shipped:pointing", "pad": "' + b"x" * (2**20 - 66)

    def chunks() -> Iterator[bytes]:
        sent = 0
        while sent < size:
            yield chunk
            sent += len(chunk)

    before = _resident_bytes(server.pid)
    with server.client(alice) as client:
        body = b"".join(chunks()) if framing == "content-length" else chunks()
        try:
            response = client.post("/api/v1/jobs", content=body, headers={"content-type": "application/json"})
        except httpx.WriteError:
            pytest.fail("the server closed the connection instead of answering 413")
    assert response.status_code == 413
    assert response.json()["detail"] == "the request body is over the limit of 1,048,576 bytes (MAX_JSON_BODY_BYTES)"
    assert _resident_bytes(server.pid) - before < 16 * 2**20


def test_a_flood_of_jobs_stops_at_the_users_quota(server: Server) -> None:
    flooder = server.create_user("flooder")
    task = {"user": "shipped:pointing", "episodes": 1000, "rate_hz": 500}
    with server.client(flooder) as client:
        answers = [client.post("/api/v1/jobs", json={"kind": "evaluate", "task": task}) for _ in range(11)]
        listed = client.get("/api/v1/jobs", params={"status": "queued"}).json()
    assert [response.status_code for response in answers] == [202] * 10 + [429]
    assert answers[-1].json()["detail"] == (
        "job quota: you have 10 queued or running jobs, the most at once is 10; wait for one to finish or cancel one"
    )
    assert listed["total"] == 10
    with server.client(server.create_user("bystander")) as client:
        assert client.post("/api/v1/jobs", json={"kind": "evaluate", "task": task}).status_code == 202


def test_a_device_unstable_on_its_own_is_refused_and_nothing_is_stored(server: Server, alice: str) -> None:
    stiff = BUTTON_XML.replace(b'range="-0.01 0"/>', b'range="-0.01 0" stiffness="1e12" springref="-0.005"/>')
    assert stiff != BUTTON_XML
    before = stored_files(server)
    with server.client(alice) as client:
        response = client.post("/api/v1/devices", files={"file": ("stiff.xml", stiff, "text/xml")})
    assert response.status_code == 422
    assert response.json()["detail"].startswith(
        "the device makes the simulation unstable on its own within 0.002 s (NaN, infinite or huge acceleration at "
        "joint 'press')"
    )
    assert stored_files(server) == before
