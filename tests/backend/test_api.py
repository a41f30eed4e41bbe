"""The REST API over HTTP, against a real server (once with SQLite, once with PostgreSQL)."""

from __future__ import annotations

import io
import os
import struct
import subprocess
import sys
import time
import zipfile
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from core.liveness import liveness_dir, remove_beat, write_beat
from tests.backend.conftest import (
    BUTTON_XML,
    TEST_MAX_UPLOAD_BYTES,
    UNCOMPILABLE_XML,
    Server,
    stored_files,
)

LIMIT_TEXT = "64 KiB (65,536 bytes)"


def upload(client: httpx.Client, filename: str, payload: bytes) -> httpx.Response:
    return client.post("/api/v1/devices", files={"file": (filename, payload, "application/octet-stream")})


def zip_with_parent_entry() -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr("device/button.xml", BUTTON_XML)
        archive.writestr("../escape.xml", BUTTON_XML)
    return buffer.getvalue()


def checker_message(tmp_path: Path, filename: str, payload: bytes) -> str:
    """What ``python -m sim.devices`` itself says about the file."""
    path = tmp_path / filename
    path.write_bytes(payload)
    result = subprocess.run(
        [sys.executable, "-m", "sim.devices", str(path)], capture_output=True, text=True, timeout=120, check=False
    )
    assert result.returncode == 1
    return result.stderr.strip().removeprefix("simuser: error: ")


def test_healthz_checks_the_database_and_the_workers_liveness(server: Server) -> None:
    folder = liveness_dir(server.artifacts_dir)
    without_worker = httpx.get(f"{server.base_url}/healthz")
    write_beat(folder, "celery@test", 1)
    try:
        with_worker = httpx.get(f"{server.base_url}/healthz")
        an_hour_ago = time.time() - 3600
        os.utime(next(folder.glob("*.json")), (an_hour_ago, an_hour_ago))
        silent_worker = httpx.get(f"{server.base_url}/healthz")
    finally:
        remove_beat(folder, "celery@test", 1)
    assert with_worker.status_code == 200
    assert with_worker.json() == {"status": "ok", "database": "ok", "worker": "ok", "workers": 1, "detail": None}
    # The API serves, but queued jobs wait: a monitor sees 503, and what is down.
    assert without_worker.status_code == silent_worker.status_code == 503
    assert without_worker.json() == {
        "status": "degraded",
        "database": "ok",
        "worker": "down",
        "workers": 0,
        "detail": "no worker has been alive for 60 s (none is running); queued jobs wait",
    }
    assert silent_worker.json()["detail"] == (
        "no worker has been alive for 60 s (the last, celery@test, 3600 s ago); queued jobs wait"
    )


def test_openapi_describes_the_device_routes(server: Server) -> None:
    schema = httpx.get(f"{server.base_url}/openapi.json").json()
    assert set(schema["paths"]["/api/v1/devices"]) == {"get", "post"}
    assert set(schema["paths"]["/api/v1/devices/{device_id}"]) == {"get", "delete"}
    assert "HTTPBearer" in schema["components"]["securitySchemes"]


@pytest.mark.parametrize("token", [None, "not-a-real-token"], ids=["no token", "bad token"])
def test_requests_without_a_valid_token_get_401_with_a_hint(server: Server, token: str | None) -> None:
    with server.client(token) as client:
        response = client.get("/api/v1/devices")
    assert response.status_code == 401
    assert response.headers["WWW-Authenticate"] == "Bearer"
    assert "Authorization: Bearer <token>" in response.json()["detail"]
    assert "python -m backend users create NAME" in response.json()["detail"]


def test_upload_of_a_valid_device_returns_its_summary(server: Server, alice: str) -> None:
    before = stored_files(server)
    with server.client(alice) as client:
        response = upload(client, "button.xml", BUTTON_XML)
        assert response.status_code == 201, response.text
        device = response.json()
        assert client.get(f"/api/v1/devices/{device['id']}").json() == device
        assert device["id"] in [listed["id"] for listed in client.get("/api/v1/devices").json()]
    assert device["name"] == "button"
    assert device["filename"] == "button.xml"
    assert device["size_bytes"] == len(BUTTON_XML)
    summary = device["summary"]
    assert summary["sites"] == ["target", "rim"]
    assert summary["site_radii_m"] == pytest.approx([0.005, 0.002])
    assert (summary["bodies"], summary["geoms"], summary["joints"], summary["meshes"]) == (2, 2, 1, 0)
    assert summary["bbox_min_m"] == pytest.approx([-0.05, -0.05, 0.09])
    assert summary["bbox_max_m"] == pytest.approx([0.05, 0.05, 0.12])
    new_file, preview = sorted(stored_files(server) - before, key=lambda path: len(path.name))
    assert new_file.read_bytes() == BUTTON_XML
    assert new_file.parent.name == "devices"
    assert preview.name == f"{new_file.name}.preview.png"


def test_upload_takes_an_explicit_name(server: Server, alice: str) -> None:
    with server.client(alice) as client:
        response = client.post(
            "/api/v1/devices", files={"file": ("button.xml", BUTTON_XML)}, data={"name": "Big red button"}
        )
    assert response.status_code == 201, response.text
    assert response.json()["name"] == "Big red button"


@pytest.mark.parametrize(
    ("filename", "payload"),
    [("broken.xml", UNCOMPILABLE_XML), ("device.zip", zip_with_parent_entry()), ("../../evil.xml", b"<mujoco")],
    ids=["does not compile", "zip with ..", "not well-formed"],
)
def test_rejected_upload_gets_the_checkers_message_and_stores_nothing(
    server: Server, alice: str, tmp_path: Path, filename: str, payload: bytes
) -> None:
    with server.client(alice) as client:
        devices_before = client.get("/api/v1/devices").json()
        files_before = stored_files(server)
        response = upload(client, filename, payload)
        assert response.status_code == 422, response.text
        assert response.json()["detail"] == checker_message(tmp_path, Path(filename).name, payload)
        assert client.get("/api/v1/devices").json() == devices_before
    assert stored_files(server) == files_before


def test_zip_rejection_names_the_offending_entry(server: Server, alice: str) -> None:
    with server.client(alice) as client:
        response = upload(client, "device.zip", zip_with_parent_entry())
    assert response.status_code == 422
    assert "'../escape.xml'" in response.json()["detail"]
    assert "'..'" in response.json()["detail"]


def _chunked_multipart(payload: bytes, boundary: str = "simuser-test-boundary") -> Iterator[bytes]:
    yield f'--{boundary}\r\nContent-Disposition: form-data; name="file"; filename="big.xml"\r\n\r\n'.encode()
    for start in range(0, len(payload), 16 * 1024):
        yield payload[start : start + 16 * 1024]
    yield f"\r\n--{boundary}--\r\n".encode()


@pytest.mark.parametrize(
    "how",
    ["declared length over the limit", "file just over the limit", "chunked body over the limit"],
)
def test_oversize_upload_gets_413_naming_the_limit(server: Server, alice: str, how: str) -> None:
    files_before = stored_files(server)
    with server.client(alice) as client:
        devices_before = client.get("/api/v1/devices").json()
        if how == "declared length over the limit":
            response = upload(client, "big.xml", b"x" * (3 * TEST_MAX_UPLOAD_BYTES))
        elif how == "file just over the limit":
            # Within the multipart allowance of the body limit: the read size catches it.
            response = upload(client, "big.xml", b"x" * (TEST_MAX_UPLOAD_BYTES + 1))
        else:
            response = client.post(
                "/api/v1/devices",
                content=_chunked_multipart(b"x" * (3 * TEST_MAX_UPLOAD_BYTES)),
                headers={"Content-Type": "multipart/form-data; boundary=simuser-test-boundary"},
            )
            assert "content-length" not in response.request.headers
        assert response.status_code == 413, response.text
        assert LIMIT_TEXT in response.json()["detail"]
        assert client.get("/api/v1/devices").json() == devices_before
    assert stored_files(server) == files_before


def test_upload_at_the_limit_is_accepted(server: Server, alice: str) -> None:
    padding = TEST_MAX_UPLOAD_BYTES - len(BUTTON_XML) - len("<!---->\n")
    payload = BUTTON_XML + b"<!--" + b"p" * padding + b"-->\n"
    assert len(payload) == TEST_MAX_UPLOAD_BYTES
    with server.client(alice) as client:
        response = upload(client, "padded.xml", payload)
    assert response.status_code == 201, response.text
    assert response.json()["size_bytes"] == TEST_MAX_UPLOAD_BYTES


def test_another_users_device_is_not_found(server: Server, alice: str, bob: str) -> None:
    with server.client(alice) as client:
        device_id = upload(client, "button.xml", BUTTON_XML).json()["id"]
    with server.client(bob) as client:
        assert client.get(f"/api/v1/devices/{device_id}").status_code == 404
        assert client.delete(f"/api/v1/devices/{device_id}").status_code == 404
        assert device_id not in [device["id"] for device in client.get("/api/v1/devices").json()]
    with server.client(alice) as client:
        assert client.get(f"/api/v1/devices/{device_id}").status_code == 200


def test_preview_is_served_to_the_owner_only(server: Server, alice: str, bob: str) -> None:
    with server.client(alice) as client:
        device_id = upload(client, "button.xml", BUTTON_XML).json()["id"]
        preview = client.get(f"/api/v1/devices/{device_id}/preview.png")
    with server.client(bob) as client:
        foreign = client.get(f"/api/v1/devices/{device_id}/preview.png")
    assert preview.status_code == 200 and preview.headers["content-type"] == "image/png"
    assert preview.content.startswith(b"\x89PNG\r\n\x1a\n")
    assert struct.unpack(">II", preview.content[16:24]) == (480, 360)
    assert foreign.status_code == 404
    assert foreign.json() == {"detail": f"no device {device_id} in your account"}


def test_delete_removes_the_row_and_the_file(server: Server, alice: str) -> None:
    files_before = stored_files(server)
    with server.client(alice) as client:
        device_id = upload(client, "button.xml", BUTTON_XML).json()["id"]
        stored = stored_files(server) - files_before
        assert len(stored) == 2  # the device and its preview
        response = client.delete(f"/api/v1/devices/{device_id}")
        assert response.status_code == 204
        assert not any(path.exists() for path in stored)
        assert client.get(f"/api/v1/devices/{device_id}/preview.png").status_code == 404
        assert client.get(f"/api/v1/devices/{device_id}").status_code == 404
        assert client.delete(f"/api/v1/devices/{device_id}").status_code == 404
    assert stored_files(server) == files_before


def test_unknown_device_id_is_404_and_a_malformed_one_422(server: Server, alice: str) -> None:
    with server.client(alice) as client:
        missing = client.get("/api/v1/devices/00000000-0000-4000-8000-000000000000")
        malformed = client.get("/api/v1/devices/not-a-uuid")
    assert missing.status_code == 404
    assert missing.json() == {"detail": "no device 00000000-0000-4000-8000-000000000000 in your account"}
    assert malformed.status_code == 422
