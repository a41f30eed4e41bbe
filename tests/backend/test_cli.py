"""``python -m backend users create`` in a subprocess, against the same database as the running server."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from tests.backend.conftest import REPO_ROOT, Server, server_env


def test_users_create_prints_a_working_token_on_its_last_line(server: Server) -> None:
    result = server.cli("users", "create", "carol")
    assert result.returncode == 0, result.stderr
    token = result.stdout.strip().splitlines()[-1]
    assert token == token.strip() and len(token) >= 40
    with server.client(token) as client:
        response = client.get("/api/v1/devices")
    assert response.status_code == 200
    assert response.json() == []


def test_users_create_refuses_a_taken_name_in_one_line(server: Server) -> None:
    assert server.cli("users", "create", "dave").returncode == 0
    result = server.cli("users", "create", "dave")
    assert result.returncode == 1
    assert result.stdout == ""
    assert result.stderr == "simuser: error: a user named 'dave' already exists; pick another name\n"


def test_users_create_refuses_an_invalid_name(server: Server) -> None:
    result = server.cli("users", "create", "no spaces")
    assert result.returncode == 1
    assert result.stderr.startswith("simuser: error: invalid user name 'no spaces'")


def test_cli_refuses_unsafe_settings_in_one_line(server: Server) -> None:
    env = {**server.env, "DATABASE_URL": "sqlite:///:memory:"}
    result = Server(server.base_url, server.data_dir, env).cli("users", "create", "erin")
    assert result.returncode == 1
    assert result.stderr.startswith("simuser: error: invalid DATABASE_URL: ")
    assert len(result.stderr.splitlines()) == 1


def test_users_create_migrates_a_new_database_first(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "backend", "users", "create", "grace"],
        cwd=REPO_ROOT,
        env=server_env(tmp_path, None, port=8000),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("created user 'grace' (id 1)")
    assert (tmp_path / "simuser.db").is_file()
