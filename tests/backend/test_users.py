"""``GET /api/v1/me`` and ``GET /api/v1/trained-users``, and the web UI served beside the API."""

from __future__ import annotations

import uuid
from datetime import timedelta
from pathlib import Path

from sqlalchemy.orm import Session

from backend.services.trained_users import shipped_users, shipped_users_dir, trained_users
from backend.services.users import create_user
from core.models import Job, JobKind, JobStatus, utc_now
from tests.backend.conftest import REPO_ROOT, Server

SHIPPED_DIR = REPO_ROOT / "sim" / "users"


def test_me_names_the_tokens_user(server: Server, alice: str) -> None:
    with server.client(alice) as client:
        response = client.get("/api/v1/me")
    assert response.status_code == 200
    assert response.json() == {"name": "alice"}


def test_me_without_a_valid_token_is_401(server: Server) -> None:
    with server.client() as client:
        assert client.get("/api/v1/me").status_code == 401
    with server.client("not-a-token") as client:
        assert client.get("/api/v1/me").status_code == 401
        assert client.get("/api/v1/trained-users").status_code == 401


def test_trained_users_start_with_the_shipped_ones(server: Server, bob: str) -> None:
    with server.client(bob) as client:
        response = client.get("/api/v1/trained-users")
    assert response.status_code == 200
    users = response.json()
    shipped = sorted(path.name for path in SHIPPED_DIR.iterdir() if (path / "config.toml").is_file())
    assert "pointing" in shipped and len(shipped) > 1
    # The default user (the one evaluations take when the designer trained none) first, then by name.
    expected = ["pointing", *(name for name in shipped if name != "pointing")]
    assert [user["id"] for user in users] == [f"shipped:{name}" for name in expected]
    pointing = users[0]
    assert (pointing["name"], pointing["source"], pointing["created_at"]) == ("pointing", "shipped", None)
    assert pointing["config"]["task"] == "pointing"
    assert pointing["config"]["training"]["total_steps"] > 0
    # Each says whether it sees or reads the target's coordinates, as its config has it.
    for user in users:
        perception = user["config"]["perception"]
        seeing = perception.get("vision") is not None and not perception["target"]
        assert user["perception"] == ("vision" if seeing else "privileged"), user["id"]
    assert pointing["perception"] == "privileged"


def test_the_shipped_users_are_found_without_importing_sim() -> None:
    assert shipped_users_dir() == SHIPPED_DIR


def test_only_folders_with_a_config_are_shipped_users(tmp_path: Path) -> None:
    (tmp_path / "reaching").mkdir()
    (tmp_path / "reaching" / "config.toml").write_text('task = "pointing"\n[training]\ntotal_steps = 5\n')
    (tmp_path / "half-copied").mkdir()
    (tmp_path / "notes.txt").write_text("not a user")
    (tmp_path / "seeing").mkdir()
    (tmp_path / "seeing" / "config.toml").write_text('task = "pointing"\n[perception]\ntarget = false\n'
                                                      '[perception.vision]\nchannels = ["depth"]\n')  # fmt: skip
    users = shipped_users(tmp_path)
    assert (users[0].id, users[0].config) == ("shipped:reaching", {"task": "pointing", "training": {"total_steps": 5}})
    assert [(user.id, user.perception) for user in users] == [
        ("shipped:reaching", "privileged"),
        ("shipped:seeing", "vision"),
    ]
    assert shipped_users(tmp_path / "missing") == []


def test_trained_users_are_the_owners_succeeded_trainings_newest_first(session: Session, tmp_path: Path) -> None:
    # The PostgreSQL database lives for the whole test session: names of this test's own.
    suffix = uuid.uuid4().hex[:8]
    alice = create_user(session, f"alice-{suffix}").user
    bob = create_user(session, f"bob-{suffix}").user
    now = utc_now()

    def job(owner_id: int, kind: JobKind, status: JobStatus, age_s: float) -> Job:
        row = Job(
            owner_id=owner_id,
            kind=kind.value,
            status=status.value,
            config={"training": {"total_steps": 1000}},
            created_at=now - timedelta(seconds=age_s),
        )
        session.add(row)
        return row

    older = job(alice.id, JobKind.TRAIN, JobStatus.SUCCEEDED, 60)
    newer = job(alice.id, JobKind.TRAIN, JobStatus.SUCCEEDED, 10)
    job(alice.id, JobKind.TRAIN, JobStatus.FAILED, 5)
    job(alice.id, JobKind.TRAIN, JobStatus.RUNNING, 5)
    job(alice.id, JobKind.EVALUATE, JobStatus.SUCCEEDED, 5)
    job(bob.id, JobKind.TRAIN, JobStatus.SUCCEEDED, 5)
    session.commit()

    found = trained_users(session, alice.id, tmp_path)
    assert [user.id for user in found] == [newer.id, older.id]
    assert found[0].source == "training"
    assert found[0].name == f"training {newer.id[:8]}"
    assert found[0].config == {"training": {"total_steps": 1000}}
    assert found[0].created_at == newer.created_at


def test_the_web_ui_is_served_at_the_root_without_hiding_the_api(server: Server, alice: str) -> None:
    with server.client(alice) as client:
        index = client.get("/")
        script = client.get("/js/app.js")
        health = client.get("/healthz")
        schema = client.get("/openapi.json")
        missing_api = client.get("/api/v1/no-such-thing")
        post_missing = client.post("/api/v1/jobs/00000000-0000-0000-0000-000000000000/no-such-action")
        missing_file = client.get("/no-such-page.html")
    assert index.status_code == 200
    assert index.headers["content-type"].startswith("text/html")
    assert '<script type="module" src="/js/app.js">' in index.text
    assert script.status_code == 200
    assert "javascript" in script.headers["content-type"]
    assert health.json()["database"] == "ok"
    assert schema.json()["info"]["title"] == "simuser"
    for response in (missing_api, post_missing, missing_file):
        assert response.status_code == 404
        assert response.json() == {"detail": "Not Found"}
