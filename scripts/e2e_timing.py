"""How long an evaluation takes end to end, through a real server and a real worker on the embedded broker.

Starts ``python -m backend serve`` and ``python -m worker`` on a data dir (a fresh temporary one by default),
creates a user (unless ``--token`` names one), submits ``{"kind": "evaluate", "task": {...}}``, polls it until
it finishes and prints one JSON line: submit->running, running->succeeded and total seconds, from the job's own
timestamps, and the summary's success rate.

    .venv/bin/python scripts/e2e_timing.py [--user shipped:pointing | --user TRAIN_JOB_ID --data-dir D --token T]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path
from typing import Any

import httpx
from local_stack import REPO_ROOT, free_port, running, running_server, stack_env

SHIPPED_PREFIX = "shipped:"
#: Where shipped users live, each with its final policy (as `sim.user.shipped_users` reads them).
SHIPPED_USERS_DIR = REPO_ROOT / "sim" / "users"
SHIPPED_POLICY = "policy.zip"
POLL_INTERVAL_S = 0.5
FINISHED = ("succeeded", "failed", "cancelled")


def missing_shipped_user(user: str) -> str | None:
    """Why the shipped user ``user`` cannot be evaluated, or None; read from disk, so that no process starts."""
    name = user.removeprefix(SHIPPED_PREFIX)
    if not user.startswith(SHIPPED_PREFIX) or (SHIPPED_USERS_DIR / name / SHIPPED_POLICY).is_file():
        return None
    present = sorted(path.parent.name for path in SHIPPED_USERS_DIR.glob(f"*/{SHIPPED_POLICY}"))
    return f"no shipped user {name!r} in {SHIPPED_USERS_DIR} (shipped: {', '.join(present) or 'none'})"


def create_token(env: dict[str, str], name: str) -> str:
    result = subprocess.run(
        [sys.executable, "-m", "backend", "users", "create", name],
        cwd=REPO_ROOT,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return result.stdout.strip().splitlines()[-1]


def seconds_between(start: str, end: str) -> float:
    return round((datetime.fromisoformat(end) - datetime.fromisoformat(start)).total_seconds(), 3)


def run_evaluation(client: httpx.Client, task: dict[str, Any], timeout_s: float) -> dict[str, Any]:
    """Submit the evaluation, poll it until it finishes, and return the timing line."""
    submitted = client.post("/api/v1/jobs", json={"kind": "evaluate", "task": task})
    if submitted.status_code != 202:
        raise SystemExit(f"e2e_timing: the server refused the job ({submitted.status_code}): {submitted.text}")
    job_id = submitted.json()["id"]
    deadline = time.monotonic() + timeout_s
    while (job := client.get(f"/api/v1/jobs/{job_id}").raise_for_status().json())["status"] not in FINISHED:
        if time.monotonic() > deadline:
            raise SystemExit(f"e2e_timing: job {job_id} still {job['status']} after {timeout_s:g} s")
        time.sleep(POLL_INTERVAL_S)
    if job["status"] != "succeeded":
        raise SystemExit(f"e2e_timing: job {job_id} {job['status']}: {job['error']}")
    summary = client.get(f"/api/v1/jobs/{job_id}/summary").raise_for_status().json()
    return {
        "job": job_id,
        "user": task["user"],
        "episodes": task["episodes"],
        "rate_hz": task["rate_hz"],
        "submit_to_running_s": seconds_between(job["created_at"], job["started_at"]),
        "running_to_succeeded_s": seconds_between(job["started_at"], job["finished_at"]),
        "total_s": seconds_between(job["created_at"], job["finished_at"]),
        "trials": summary["trials"],
        "success_rate": summary["success_rate"],
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--user", default="shipped:pointing", help="'shipped:NAME' or a succeeded training job's id")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--rate-hz", type=float, default=100.0)
    parser.add_argument("--data-dir", type=Path, help="an existing data dir (with --token); default: a fresh one")
    parser.add_argument("--token", help="the API token of a user in --data-dir; default: a new user")
    parser.add_argument("--timeout-s", type=float, default=1800.0, help="give up on the job after this long")
    args = parser.parse_args(argv)
    if (problem := missing_shipped_user(args.user)) is not None:
        print(f"e2e_timing: {problem}", file=sys.stderr)
        return 1
    task = {"user": args.user, "episodes": args.episodes, "rate_hz": args.rate_hz}
    with tempfile.TemporaryDirectory(prefix="simuser-e2e-") as tmp:
        data_dir = args.data_dir.resolve() if args.data_dir else Path(tmp)
        logs = Path(tmp)
        env = stack_env(data_dir, free_port())
        with (
            running_server(env, logs / "server.log") as base_url,
            running([sys.executable, "-m", "worker"], env, logs / "worker.log"),
        ):
            token = args.token or create_token(env, f"e2e-{int(time.time())}")
            with httpx.Client(base_url=base_url, headers={"Authorization": f"Bearer {token}"}, timeout=60) as client:
                print(json.dumps(run_evaluation(client, task, args.timeout_s)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
