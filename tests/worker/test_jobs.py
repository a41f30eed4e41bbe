"""Jobs end to end: the REST API queues them, a real worker process runs them with `sim`, the API serves results."""

from __future__ import annotations

import csv
import io
import json
import time
import uuid
from typing import Any

import numpy as np
import pytest

from sim.tasks import task_entry
from tests.worker.conftest import ROLLOUT_STEPS, TINY_TRAINING, Stack, training

#: The columns of a pointing evaluation's trials.csv, as its results schema names them.
TRIAL_COLUMNS = list(task_entry("pointing").results.trial_columns)
TINY_EVALUATION = {"episodes": 2, "rate_hz": 20, "variant": "random"}


def succeeded(stack: Stack, token: str, job: dict[str, Any], timeout_s: float = 90.0) -> dict[str, Any]:
    finished = stack.wait_until_finished(token, job["id"], timeout_s)
    assert finished["status"] == "succeeded", finished
    return finished


def checkpoint_steps(stack: Stack, job_id: str) -> list[int]:
    return sorted(int(path.stem.split("_")[1]) for path in (stack.run_dir(job_id) / "checkpoints").glob("step_*.zip"))


@pytest.fixture(scope="module")
def trained(stack: Stack) -> dict[str, Any]:
    """Alice's tiny training job, succeeded."""
    return succeeded(stack, stack.alice, stack.submit(stack.alice, "train", TINY_TRAINING))


@pytest.fixture(scope="module")
def evaluated(stack: Stack, trained: dict[str, Any]) -> dict[str, Any]:
    """Alice's evaluation of that training job, succeeded."""
    job = stack.submit(stack.alice, "evaluate", {"user": trained["id"], **TINY_EVALUATION})
    return succeeded(stack, stack.alice, job)


@pytest.mark.slow
def test_training_job_succeeds_with_its_progress_and_resolved_config(stack: Stack, trained: dict[str, Any]) -> None:
    assert trained["kind"] == "train" and trained["attempts"] == 1 and trained["error"] is None
    assert trained["started_at"] <= trained["finished_at"]
    progress = trained["progress"]
    assert (progress["steps_done"], progress["total_steps"]) == (256, 256)
    assert progress["steps_per_s"] > 0 and progress["eta_s"] == 0
    assert progress["metrics"]["step"] == 256 and progress["resumed_from_step"] is None
    assert progress["worker"].startswith("celery@")
    # The stored config is the resolved one: the request's values and every default.
    assert trained["config"]["ppo"]["n_envs"] == 2 and trained["config"]["ppo"]["net_arch"] == [32, 32]
    assert trained["config"]["ppo"]["learning_rate"] == 3e-4
    run_dir = stack.run_dir(trained["id"])
    assert (run_dir / "policy.zip").is_file()
    logged = [json.loads(line)["step"] for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert logged == [ROLLOUT_STEPS, 2 * ROLLOUT_STEPS]


@pytest.mark.slow
def test_evaluation_of_a_training_job_serves_its_results(stack: Stack, evaluated: dict[str, Any]) -> None:
    assert evaluated["config"] == {
        "user": evaluated["config"]["user"],
        **TINY_EVALUATION,
        "seed": 0,
        "device": None,
        "task_params": {},
    }
    with stack.server.client(stack.alice) as client:
        summary = client.get(f"/api/v1/jobs/{evaluated['id']}/summary")
        trials = client.get(f"/api/v1/jobs/{evaluated['id']}/trials.csv")
        trajectories = client.get(f"/api/v1/jobs/{evaluated['id']}/trajectories")
        missing_plot = client.get(f"/api/v1/jobs/{evaluated['id']}/plots/nonesuch.svg")
        report_html = client.get(f"/api/v1/jobs/{evaluated['id']}/report.html")
        report_pdf = client.get(f"/api/v1/jobs/{evaluated['id']}/report.pdf")
    assert report_html.status_code == 200 and report_html.headers["content-type"].startswith("text/html")
    assert f"{100 * summary.json()['success_rate']:.1f} %" in report_html.text
    assert report_pdf.status_code == 200 and report_pdf.headers["content-type"] == "application/pdf"
    assert report_pdf.headers["content-disposition"] == 'attachment; filename="report.pdf"'
    assert report_pdf.content.startswith(b"%PDF")
    assert summary.status_code == 200 and summary.headers["content-type"] == "application/json"
    assert (summary.json()["episodes"], summary.json()["rate_hz"], summary.json()["variant"]) == (2, 20, "random")
    assert trials.status_code == 200 and trials.headers["content-type"].startswith("text/csv")
    assert trajectories.headers["content-disposition"] == 'attachment; filename="trajectories.npz"'
    rows = list(csv.reader(io.StringIO(trials.text)))
    assert rows[0] == TRIAL_COLUMNS
    assert len(rows) - 1 == summary.json()["trials"] > 0
    assert {int(row[0]) for row in rows[1:]} <= {0, 1}
    with np.load(io.BytesIO(trajectories.content)) as arrays:
        assert {"qpos", "fingertip_m", "activation", "joint_names"} <= set(arrays.files)
        assert len(arrays["time_s"]) == len(arrays["qpos"]) > 0
    assert missing_plot.status_code == 404 and "no plot 'nonesuch'" in missing_plot.json()["detail"]


def test_plots_are_served_by_the_names_present(stack: Stack, evaluated: dict[str, Any]) -> None:
    # A briefly trained user hits too few targets for the Fitts and trajectory plots, so one is put in place
    # of what a longer evaluation draws.
    plots = stack.server.artifacts_dir / "jobs" / evaluated["id"] / "results" / "plots"
    svg = '<svg xmlns="http://www.w3.org/2000/svg" width="10" height="10"/>\n'
    (plots / "fitts.svg").write_text(svg)
    (plots / "fitts.png").write_bytes(b"not served")
    with stack.server.client(stack.alice) as client:
        served = client.get(f"/api/v1/jobs/{evaluated['id']}/plots/fitts.svg")
        as_png = client.get(f"/api/v1/jobs/{evaluated['id']}/plots/fitts.png")
        unknown = client.get(f"/api/v1/jobs/{evaluated['id']}/plots/min_jerk.svg")
        outside = client.get(f"/api/v1/jobs/{evaluated['id']}/plots/..%2F..%2Fresults%2Fsummary.svg")
    assert served.status_code == 200 and served.headers["content-type"] == "image/svg+xml"
    assert served.text == svg
    assert as_png.status_code == 404
    assert unknown.status_code == 404
    assert unknown.json()["detail"].endswith("has no plot 'min_jerk'; its plots: fitts, movement_time")
    assert outside.status_code in (404, 422)


def test_bad_training_config_is_refused_naming_the_key(stack: Stack) -> None:
    with stack.server.client(stack.alice) as client:
        before = client.get("/api/v1/jobs").json()["total"]
        wrong_type = client.post("/api/v1/jobs", json={"kind": "train", "task": {"ppo": {"n_envs": "many"}}})
        unknown = client.post("/api/v1/jobs", json={"kind": "train", "task": {"ppo": {"n_env": 2}}})
        too_big = client.post(
            "/api/v1/jobs", json={"kind": "train", "task": {"ppo": {"n_envs": 1, "n_steps": 8, "batch_size": 64}}}
        )
        after = client.get("/api/v1/jobs").json()["total"]
    assert wrong_type.status_code == 422
    assert wrong_type.json()["detail"] == "ppo.n_envs must be an integer, not 'many'"
    assert unknown.status_code == 422 and "unknown key(s) ['n_env'] in [ppo]" in unknown.json()["detail"]
    assert too_big.status_code == 422 and "batch_size must not exceed" in too_big.json()["detail"]
    assert after == before


@pytest.mark.parametrize(
    ("task", "where"),
    [
        ({"user": "shipped:pointing", "episodes": 0}, "episodes"),
        ({"user": "shipped:pointing", "episodes": 1001}, "episodes"),
        ({"user": "shipped:pointing", "rate_hz": 10}, "rate_hz"),
        ({"user": "shipped:pointing", "variant": "grid"}, "variant"),
        ({"user": "pointing"}, "user"),
        ({"user": "shipped:../etc"}, "user"),
        ({"user": "shipped:pointing", "seeds": 3}, "seeds"),
    ],
)
def test_bad_evaluation_task_is_refused(stack: Stack, task: dict[str, Any], where: str) -> None:
    with stack.server.client(stack.alice) as client:
        response = client.post("/api/v1/jobs", json={"kind": "evaluate", "task": task})
    assert response.status_code == 422
    assert response.json()["detail"][0]["loc"][-1] == where


def test_evaluation_of_an_unknown_training_job_is_refused(stack: Stack) -> None:
    job_id = str(uuid.uuid4())
    with stack.server.client(stack.alice) as client:
        response = client.post("/api/v1/jobs", json={"kind": "evaluate", "task": {"user": job_id}})
    assert response.status_code == 422
    assert response.json()["detail"] == f"no training job {job_id} in your account"


def test_an_unknown_shipped_user_is_refused_at_once(stack: Stack) -> None:
    with stack.server.client(stack.alice) as client:
        response = client.post("/api/v1/jobs", json={"kind": "evaluate", "task": {"user": "shipped:nonesuch"}})
    assert response.status_code == 422
    assert response.json()["detail"].startswith("task.user: no shipped user 'nonesuch'; shipped users: shipped:")


@pytest.mark.slow
def test_a_user_whose_files_are_gone_fails_its_evaluation_without_server_paths(
    stack: Stack, trained: dict[str, Any]
) -> None:
    lost = succeeded(stack, stack.bob, stack.submit(stack.bob, "train", TINY_TRAINING))
    run_dir = stack.run_dir(lost["id"])
    for path in [*run_dir.glob("*.zip"), *run_dir.glob("checkpoints/*")]:
        path.unlink()
    job = stack.submit(stack.bob, "evaluate", {"user": lost["id"], **TINY_EVALUATION})
    failed = stack.wait_until_finished(stack.bob, job["id"])
    assert failed["status"] == "failed" and failed["attempts"] == 1
    assert failed["error"] == "run holds neither policy.zip nor a checkpoint in checkpoints/"
    with stack.server.client(stack.bob) as client:
        results = client.get(f"/api/v1/jobs/{job['id']}/summary")
        of_training = client.get(f"/api/v1/jobs/{lost['id']}/trials.csv")
        cancel_finished = client.post(f"/api/v1/jobs/{job['id']}/cancel")
    assert results.status_code == 409
    assert (
        results.json()["detail"]
        == f"job {job['id']} is failed ({failed['error']}); its results exist once it has succeeded"
    )
    assert of_training.status_code == 404 and "is a training job" in of_training.json()["detail"]
    assert cancel_finished.status_code == 409 and "has failed already" in cancel_finished.json()["detail"]


@pytest.mark.slow
def test_a_training_starts_from_its_owners_training_job_and_no_one_elses(stack: Stack, trained: dict[str, Any]) -> None:
    start = {**TINY_TRAINING, "training": {**TINY_TRAINING["training"], "init_from": trained["id"]}}
    with stack.server.client(stack.bob) as client:
        refused = client.post("/api/v1/jobs", json={"kind": "train", "task": start})
    assert refused.status_code == 422 and refused.json()["detail"] == f"no training job {trained['id']} in your account"
    continued = succeeded(stack, stack.alice, stack.submit(stack.alice, "train", start))
    # The job and its run folder keep the reference; the folder it stands for is the worker's business.
    assert continued["config"]["training"]["init_from"] == trained["id"]
    written = (stack.run_dir(continued["id"]) / "config.toml").read_text()
    assert f'init_from = "{trained["id"]}"' in written and str(stack.server.data_dir) not in written


def test_another_users_job_is_not_found(stack: Stack, trained: dict[str, Any]) -> None:
    job_id = trained["id"]
    with stack.server.client(stack.bob) as client:
        responses = [
            client.get(f"/api/v1/jobs/{job_id}"),
            client.post(f"/api/v1/jobs/{job_id}/cancel"),
            client.get(f"/api/v1/jobs/{job_id}/summary"),
            client.get(f"/api/v1/jobs/{job_id}/trials.csv"),
            client.get(f"/api/v1/jobs/{job_id}/trajectories"),
            client.get(f"/api/v1/jobs/{job_id}/plots/fitts.svg"),
        ]
        listed = client.get("/api/v1/jobs").json()
        evaluation = client.post("/api/v1/jobs", json={"kind": "evaluate", "task": {"user": job_id}})
    for response in responses:
        assert response.status_code == 404, response.request.url
        assert response.json()["detail"] == f"no job {job_id} in your account"
    assert job_id not in [job["id"] for job in listed["items"]]
    assert evaluation.status_code == 422 and evaluation.json()["detail"] == f"no training job {job_id} in your account"
    assert stack.job(stack.alice, job_id)["status"] == "succeeded"


def test_jobs_are_listed_newest_first_by_status_and_kind(stack: Stack, evaluated: dict[str, Any]) -> None:
    with stack.server.client(stack.alice) as client:
        everything = client.get("/api/v1/jobs", params={"limit": 200}).json()
        first = client.get("/api/v1/jobs", params={"limit": 1}).json()
        second = client.get("/api/v1/jobs", params={"limit": 1, "offset": 1}).json()
        evaluations = client.get("/api/v1/jobs", params={"kind": "evaluate", "status": "succeeded"}).json()
        bad_status = client.get("/api/v1/jobs", params={"status": "done"})
    created = [job["created_at"] for job in everything["items"]]
    assert created == sorted(created, reverse=True) and everything["total"] == len(created)
    assert (first["total"], first["limit"], first["offset"]) == (everything["total"], 1, 0)
    assert [first["items"][0]["id"], second["items"][0]["id"]] == [job["id"] for job in everything["items"][:2]]
    assert evaluated["id"] in [job["id"] for job in evaluations["items"]]
    assert {(job["kind"], job["status"]) for job in evaluations["items"]} == {("evaluate", "succeeded")}
    assert evaluations["total"] == len(evaluations["items"])
    assert bad_status.status_code == 422


@pytest.mark.slow
def test_cancel_of_a_queued_and_of_a_running_job(stack: Stack, trained: dict[str, Any]) -> None:
    long = stack.submit(stack.alice, "train", training(total_steps=200 * ROLLOUT_STEPS))
    stack.wait_for(stack.alice, long["id"], lambda job: job["progress"].get("steps_done", 0) > 0)
    # One worker, one job at a time: this one waits behind the training.
    waiting = stack.submit(stack.alice, "evaluate", {"user": trained["id"], **TINY_EVALUATION})
    with stack.server.client(stack.alice) as client:
        assert client.get(f"/api/v1/jobs/{waiting['id']}").json()["status"] == "queued"
        early = client.get(f"/api/v1/jobs/{waiting['id']}/summary")
        assert early.status_code == 409
        assert early.json()["detail"] == f"job {waiting['id']} is queued; its results exist once it has succeeded"
        cancelled_queued = client.post(f"/api/v1/jobs/{waiting['id']}/cancel").json()
        cancelling = client.post(f"/api/v1/jobs/{long['id']}/cancel").json()
        listed = client.get("/api/v1/jobs", params={"status": "cancelling"}).json()["items"]
        after_listing = client.get(f"/api/v1/jobs/{long['id']}").json()["status"]
    assert cancelled_queued["status"] == "cancelled" and cancelled_queued["finished_at"] is not None
    # Cancelling until the worker has stopped it, within seconds, recording where it stopped. The worker can stop
    # it between the cancel and the listing (its rollouts here take milliseconds); until then the filter lists it.
    assert cancelling["status"] == "cancelling" and cancelling["finished_at"] is None
    assert long["id"] in [job["id"] for job in listed] or after_listing == "cancelled"
    final = stack.wait_for(stack.alice, long["id"], lambda job: job["status"] != "cancelling", timeout_s=15)
    assert final["status"] == "cancelled" and final["error"] is None and final["finished_at"] is not None
    assert 0 < final["progress"]["steps_done"] < final["progress"]["total_steps"]
    assert checkpoint_steps(stack, long["id"])[-1] == final["progress"]["steps_done"]
    assert not (stack.run_dir(long["id"]) / "policy.zip").exists()
    with stack.server.client(stack.alice) as client:
        assert client.post(f"/api/v1/jobs/{long['id']}/cancel").json()["status"] == "cancelled"

    # A later job runs; the cancelled one's message, delivered before it, was left alone.
    later = stack.submit(stack.alice, "evaluate", {"user": trained["id"], **TINY_EVALUATION})
    succeeded(stack, stack.alice, later)
    left_alone = stack.job(stack.alice, waiting["id"])
    assert (left_alone["status"], left_alone["attempts"], left_alone["started_at"]) == ("cancelled", 0, None)


@pytest.mark.slow
def test_killed_worker_is_replaced_and_the_training_resumes_from_its_checkpoint(stack: Stack) -> None:
    total = 10 * ROLLOUT_STEPS
    job = stack.submit(stack.alice, "train", training(total_steps=total))
    stack.wait_for(stack.alice, job["id"], lambda job: job["progress"].get("steps_done", 0) >= 2 * ROLLOUT_STEPS)
    stack.worker.kill()
    killed_at = time.time()
    checkpoint_before_kill = checkpoint_steps(stack, job["id"])[-1]
    assert 0 < checkpoint_before_kill < total
    assert stack.job(stack.alice, job["id"])["status"] == "running"

    stack.worker.start()
    final = succeeded(stack, stack.alice, job, timeout_s=120)
    assert final["attempts"] == 2
    resumed_from = final["progress"]["resumed_from_step"]
    assert resumed_from == checkpoint_before_kill
    assert final["progress"]["steps_done"] == total
    metrics = [json.loads(line) for line in (stack.run_dir(job["id"]) / "metrics.jsonl").read_text().splitlines()]
    after_restart = [line["step"] for line in metrics if line["time_s"] > killed_at]
    # Counting on from the checkpoint, not from zero.
    assert after_restart[0] == resumed_from + ROLLOUT_STEPS
    assert after_restart == list(range(resumed_from + ROLLOUT_STEPS, total + 1, ROLLOUT_STEPS))


def test_pointing_settings_are_refused_for_a_user_of_another_task(stack: Stack) -> None:
    with stack.server.client(stack.alice) as client:
        refused = client.post("/api/v1/jobs", json={"kind": "evaluate", "task": {
            "user": "shipped:tracking", "variant": "iso", "task_params": {"dwell_time_s": 0.2}}})  # fmt: skip
        before = client.get("/api/v1/jobs").json()["total"]
    assert refused.status_code == 422
    assert refused.json()["detail"] == (
        "shipped:tracking is a tracking user; variant, task_params apply to pointing users only: "
        "leave them out to evaluate it on its own task"
    )
    # Without a rate: the user's training rate (the shipped tracking user's is 20 Hz).
    job = stack.submit(stack.alice, "evaluate", {"user": "shipped:tracking", "episodes": 1})
    done = stack.wait_until_finished(stack.alice, job["id"])
    assert done["status"] == "succeeded", done
    with stack.server.client(stack.alice) as client:
        summary = client.get(f"/api/v1/jobs/{job['id']}/summary").json()
        assert client.get("/api/v1/jobs").json()["total"] == before + 1
    assert summary["task"] == "tracking" and 0 < summary["mean_distance_m"] < 1.0
    assert done["config"]["rate_hz"] is None and (summary["rate_hz"], summary["trained_rate_hz"]) == (20.0, 20.0)


@pytest.mark.slow
def test_evaluations_of_one_scene_store_its_compiled_model_once(stack: Stack, evaluated: dict[str, Any]) -> None:
    again = succeeded(stack, stack.alice, stack.submit(stack.alice, "evaluate", {**evaluated["config"], "seed": 5}))
    first, second = (
        stack.server.artifacts_dir / "jobs" / job["id"] / "results" / "model.mjb" for job in (evaluated, again)
    )
    assert first.samefile(second) and first.stat().st_nlink >= 3  # the two results and the shared copy
    assert first.stat().st_size > 10**6
