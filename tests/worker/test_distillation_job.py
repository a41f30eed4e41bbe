"""A training job that distils a shipped user into one that sees, over HTTP through a real worker, and the
teachers a job may not name."""

from __future__ import annotations

import uuid
from typing import Any

from sim.config import load_config
from sim.start_user import sha256_file
from sim.user import SHIPPED_USERS
from tests.worker.conftest import Stack


def distillation(teacher: str, total_steps: int = 60) -> dict[str, Any]:
    """A seeing pointing student of ``teacher`` (the shipped pointing user acts at 20 Hz under absolute control)."""
    return {
        "task": "pointing",
        "task_params": {"targets_per_episode": 1},
        "action_rate_hz": 20.0,
        "control": {"mode": "absolute"},
        "perception": {"target": False, "vision": {"channels": ["depth"]}},
        "ppo": {"n_envs": 2, "n_steps": 64, "batch_size": 64, "net_arch": [32, 32]},
        "training": {"total_steps": total_steps, "checkpoint_every_steps": 30},
        "distillation": {"teacher": teacher, "rollout_steps": 10, "updates_per_rollout": 2, "batch_size": 8},
    }


def test_a_distillation_job_teaches_a_user_that_sees(stack: Stack) -> None:
    job = stack.submit(stack.alice, "train", distillation("shipped:pointing"))
    ended = stack.wait_until_finished(stack.alice, job["id"], timeout_s=240)
    assert ended["status"] == "succeeded", ended
    assert ended["progress"]["steps_done"] == 60 and ended["progress"]["metrics"]["teacher_mixing"] < 1
    run_dir = stack.run_dir(job["id"])
    saved = load_config(run_dir / "config.toml")
    policy = SHIPPED_USERS / "pointing" / "policy.zip"
    assert saved.distillation.teacher == f"shipped:pointing@sha256:{sha256_file(policy)}"
    assert saved.perception.vision is not None and not saved.perception.target
    assert (run_dir / "policy.zip").is_file() and (run_dir / "vecnormalize.pkl").is_file()


def test_a_distillation_job_names_a_teacher_the_account_may_use(stack: Stack) -> None:
    unknown = str(uuid.uuid4())
    cases = {
        "": "distillation.teacher: name the user to learn from",
        "/work/users/pointing": "distillation.teacher: name a shipped user as 'shipped:<name>'",
        "shipped:nobody": "distillation.teacher: no shipped user 'nobody'",
        unknown: f"training job {unknown}",
    }
    with stack.server.client(stack.alice) as client:
        before = client.get("/api/v1/jobs").json()["total"]
        for teacher, detail in cases.items():
            response = client.post("/api/v1/jobs", json={"kind": "train", "task": distillation(teacher)})
            assert response.status_code in (404, 422), (teacher, response.text)
            assert detail in response.json()["detail"], (teacher, response.json())
        restarted = {
            **distillation("shipped:pointing"),
            "training": {"total_steps": 60, "init_from": "shipped:pointing"},
        }
        refused = client.post("/api/v1/jobs", json={"kind": "train", "task": restarted})
        assert refused.status_code == 422 and "drop training.init_from" in refused.json()["detail"]
        # A student its teacher cannot teach is refused at once, saying what to change, not left to fail.
        for change, detail in (
            ({"action_rate_hz": 100.0}, "the teacher acts at 20 Hz, the student at 100 Hz (set action_rate_hz = 20)"),
            ({"control": {"mode": "relative"}}, "the teacher's [control] differs from the student's"),
        ):
            mismatched = client.post(
                "/api/v1/jobs", json={"kind": "train", "task": {**distillation("shipped:pointing"), **change}}
            )
            assert mismatched.status_code == 422 and detail in mismatched.json()["detail"], mismatched.text
        seeing = client.post("/api/v1/jobs", json={"kind": "train", "task": distillation("shipped:pointing_vision")})
        assert seeing.status_code == 422, seeing.text
        assert "the teacher 'shipped:pointing_vision' sees through the eye itself" in seeing.json()["detail"]
        assert client.get("/api/v1/jobs").json()["total"] == before
