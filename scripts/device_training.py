"""Training a user on a designer's device through the platform, as a designer would (issue 18's figures).

Starts a server on a fresh data dir with real Redis and one worker (pinned to one core), uploads a device written
as MJCF in ``tests/sim/device_models.py`` over HTTP, submits a training job on it that starts from a shipped user,
follows its progress, then evaluates the trained user over HTTP on several seeds. Prints a JSON line per progress
sample and per evaluation, and a last one with the training's wall time and the evaluations' mean and range.

    .venv/bin/python scripts/device_training.py --device panel --steps 1000000
    .venv/bin/python scripts/device_training.py --device keypad --steps 2500000 --log-std-ceiling -1.4 -2.5
    .venv/bin/python scripts/device_training.py --device keypad --steps 1500000 --wrong-press-penalty 4
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import uuid
from datetime import datetime
from pathlib import Path
from typing import Any

import httpx
from local_stack import REPO_ROOT, free_port, running, running_server, stack_env

sys.path.insert(0, str(REPO_ROOT))
from tests.sim import device_models

REDIS_URL = "redis://127.0.0.1:6379/0"
#: Where the devices sit: their origin 50 cm ahead, 10 cm right of and 15 cm below the shoulder.
POSITION_M = [0.5, -0.1, -0.15]
#: Device -> (its MJCF, the training's task parameters, evaluation episodes per seed).
DEVICES: dict[str, tuple[str, dict[str, Any], int]] = {
    # Four spring buttons in a 2×2 grid under a colour display: 10 stimuli an episode, 100 per seed.
    "panel": (device_models.button_panel(), {"goal": "choice_reaction", "trials_per_episode": 10}, 10),
    # A 12-key keypad, random 4-digit codes, two an episode: 50 codes per seed.
    "keypad": (device_models.keypad(), {"goal": "press_sequence", "sequence_length": 4, "trials_per_episode": 8}, 25),
}


def create_user(env: dict[str, str]) -> str:
    done = subprocess.run([sys.executable, "-m", "backend", "users", "create", f"device-{uuid.uuid4().hex[:8]}"],
                          env=env, capture_output=True, text=True, check=True)  # fmt: skip
    return done.stdout.strip().splitlines()[-1]


def wait(client: httpx.Client, job_id: str, timeout_s: float, on_progress=None) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while True:
        job = client.get(f"/api/v1/jobs/{job_id}").json()
        if on_progress is not None:
            on_progress(job)
        if job["status"] in ("succeeded", "failed", "cancelled"):
            return job
        if time.monotonic() > deadline:
            raise RuntimeError(f"job {job_id} did not end within {timeout_s:g} s")
        time.sleep(10 if on_progress else 2)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", choices=sorted(DEVICES), default="panel")
    parser.add_argument("--steps", type=int, default=1_000_000, help="training steps (default 1,000,000)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1000, 2000, 3000])
    parser.add_argument("--core", type=int, default=None, help="pin the worker to this core (default: the last)")
    parser.add_argument("--log-std-ceiling", type=float, nargs=2, metavar=("START", "FINAL"), default=None,
                        help="narrow the policy's exploration over the training (ppo.log_std_ceiling)")  # fmt: skip
    parser.add_argument("--wrong-press-penalty", type=float, default=None,
                        help="reward taken for each press of a wrong button (wrong_press_penalty)")  # fmt: skip
    parser.add_argument("--keep", type=Path, default=None,
                        help="keep the platform's data (database, the trained run) in this new folder")  # fmt: skip
    args = parser.parse_args()
    if args.keep is not None and args.keep.exists():
        parser.error(f"--keep {args.keep}: the folder exists; name a new one")
    mjcf, task_params, episodes = DEVICES[args.device]
    if args.wrong_press_penalty is not None:
        task_params = {**task_params, "wrong_press_penalty": args.wrong_press_penalty}
    core = args.core if args.core is not None else sorted(os.sched_getaffinity(0))[-1]
    with tempfile.TemporaryDirectory() as folder:
        data_dir = Path(folder) if args.keep is None else args.keep
        data_dir.mkdir(parents=True, exist_ok=True)
        env = {**stack_env(data_dir, free_port()), "REDIS_URL": REDIS_URL,
               "REDIS_KEY_PREFIX": f"simuser-device-{uuid.uuid4().hex[:8]}:"}  # fmt: skip
        worker = ["taskset", "-c", str(core), sys.executable, "-m", "worker", "--hostname", "device@%h"]
        with running_server(env, data_dir / "server.log") as base_url, running(worker, env, data_dir / "worker.log"):
            token = create_user(env)
            with httpx.Client(base_url=base_url, headers={"Authorization": f"Bearer {token}"}, timeout=60) as client:
                upload = client.post("/api/v1/devices", files={"file": (f"{args.device}.xml", mjcf.encode())})
                upload.raise_for_status()
                device = upload.json()
                elements = [(e["name"], e["kind"]) for e in device["summary"]["elements"]]
                print(json.dumps({"device": args.device, "elements": elements}), flush=True)
                request = {
                    "kind": "train",
                    "task": {
                        "task": "device",
                        "task_params": task_params,
                        "perception": {"tactile": True, "target": True, "target_relative_to": "fingertip"},
                        "training": {"total_steps": args.steps, "init_from": "shipped:choice_reaction", "seed": 5},
                    },
                    "device": {"id": device["id"], "position_m": POSITION_M},
                }
                if args.log_std_ceiling is not None:
                    request["task"]["ppo"] = {"log_std_ceiling": args.log_std_ceiling}
                submitted = client.post("/api/v1/jobs", json=request)
                if submitted.status_code != 202:
                    raise RuntimeError(f"training refused: {submitted.status_code} {submitted.text}")
                job_id = submitted.json()["id"]
                started = time.monotonic()
                curve: list[dict[str, Any]] = []

                def progress(job: dict[str, Any]) -> None:
                    done = (job.get("progress") or {}).get("steps_done")
                    rate = ((job.get("progress") or {}).get("metrics") or {}).get("success_rate")
                    if done is not None and (not curve or curve[-1]["steps"] != done):
                        curve.append({"steps": done, "wall_s": round(time.monotonic() - started, 1),
                                      "training_success": rate})  # fmt: skip
                        print(json.dumps(curve[-1]), flush=True)

                trained = wait(client, job_id, timeout_s=4 * 3600, on_progress=progress)
                if trained["status"] != "succeeded":
                    raise RuntimeError(f"training {trained['status']}: {trained.get('error')}")
                # The job's own start and end: its time in the queue and the evaluations are not counted.
                wall_s = (datetime.fromisoformat(trained["finished_at"])
                          - datetime.fromisoformat(trained["started_at"])).total_seconds()  # fmt: skip
                figures = []
                for seed in args.seeds:
                    evaluation = {"kind": "evaluate", "task": {"user": job_id, "episodes": episodes, "seed": seed}}
                    answer = client.post("/api/v1/jobs", json=evaluation)
                    if answer.status_code != 202:
                        raise RuntimeError(f"evaluation refused: {answer.status_code} {answer.text}")
                    ended = wait(client, answer.json()["id"], timeout_s=3600)
                    if ended["status"] != "succeeded":
                        raise RuntimeError(f"evaluation {ended['status']}: {ended.get('error')}")
                    summary = client.get(f"/api/v1/jobs/{ended['id']}/summary").json()
                    line = {"seed": seed, "trials": summary["trials"], "success_rate": summary["success_rate"],
                            "mean_operate_time_s": summary["mean_operate_time_s"],
                            "sequences": summary.get("sequences"), "fitts": summary.get("fitts"),
                            "time_by_distance": summary.get("time_by_distance"),
                            "device": summary["task_params"].get("device_path")}  # fmt: skip
                    figures.append(line)
                    print(json.dumps(line), flush=True)
    rates = [line["success_rate"] for line in figures]
    codes = [line["sequences"]["success_rate"] for line in figures if line["sequences"]]
    result: dict[str, Any] = {
        "device": args.device,
        "steps": args.steps,
        "training_wall_s": round(wall_s, 1),
        "success_mean": sum(rates) / len(rates),
        "success_range": [min(rates), max(rates)],
    }
    if codes:
        result |= {"codes_mean": sum(codes) / len(codes), "codes_range": [min(codes), max(codes)]}
    print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
