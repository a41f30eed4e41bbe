"""Wall time of one design study on one worker and on two, sharing real Redis: the fan-out's speed-up.

Starts a server on a fresh data dir (SQLite, or ``--database-url``) with ``REDIS_URL`` (keys under a prefix of
their own), uploads a six-target panel, then for each round: starts N workers (``python -m worker``, one
process each, one core each with ``taskset`` when there are enough cores), submits the same study of
``--conditions`` conditions (a grid over the panel's distance), waits until it is compared, and stops the
workers. Rounds alternate one and two workers, so that a machine whose speed drifts biases neither. Prints a
JSON line per round and a last one with the median wall times and their ratio (two workers / one).

    .venv/bin/python scripts/study_fanout.py [--rounds 2] [--conditions 6] [--episodes 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import httpx
from local_stack import free_port, running, running_server, stack_env

REDIS_URL = "redis://127.0.0.1:6379/0"
#: Six 7 cm targets on a panel that faces the user: each trial picks another one at random. (The shipped user
#: stops at the edge of smaller ones: issue 15.)
PANEL_XML = """<mujoco model="six">
  <worldbody>
    <body name="panel">
      <geom type="box" size="0.01 0.25 0.18"/>
      <site name="target_1" pos="-0.02 0.16 0.09" size="0.07"/>
      <site name="target_2" pos="-0.02 0 0.09" size="0.07"/>
      <site name="target_3" pos="-0.02 -0.16 0.09" size="0.07"/>
      <site name="target_4" pos="-0.02 0.16 -0.09" size="0.07"/>
      <site name="target_5" pos="-0.02 0 -0.09" size="0.07"/>
      <site name="target_6" pos="-0.02 -0.16 -0.09" size="0.07"/>
    </body>
  </worldbody>
</mujoco>
"""


def create_user(env: dict[str, str]) -> str:
    done = subprocess.run([sys.executable, "-m", "backend", "users", "create", f"bench-{uuid.uuid4().hex[:8]}"],
                          env=env, capture_output=True, text=True, check=True)  # fmt: skip
    return done.stdout.strip().splitlines()[-1]


def wait_for_workers(client: httpx.Client, count: int, timeout_s: float = 120) -> None:
    """Until /healthz counts ``count`` workers alive (each beats once it consumes), and the stopped ones gone."""
    deadline = time.monotonic() + timeout_s
    while client.get("/healthz").json().get("workers") != count:
        if time.monotonic() > deadline:
            raise RuntimeError(f"{count} worker(s) were not up within {timeout_s:g} s")
        time.sleep(0.5)
    time.sleep(2)  # past the beat: the worker's consumer is running


def run_study(client: httpx.Client, device_id: str, conditions: int, episodes: int, seed: int) -> float:
    forward = [round(0.5 + 0.02 * i, 2) for i in range(conditions)]
    study = {
        "name": "fan-out",
        "user": "shipped:pointing",
        "episodes": episodes,
        "seed": seed,
        "task_params": {"targets_per_episode": 6},
        "device": {"id": device_id, "position_m": [0.55, -0.1, 0.0]},
        "grid": {"device.position_m.forward": forward},
    }
    started = time.monotonic()
    response = client.post("/api/v1/studies", json=study)
    response.raise_for_status()
    study_id = response.json()["id"]
    while (state := client.get(f"/api/v1/studies/{study_id}").json())["status"] not in ("succeeded", "failed"):
        time.sleep(0.2)
    wall_s = time.monotonic() - started
    if state["status"] != "succeeded":
        raise RuntimeError(f"the study failed: {state}")
    return wall_s


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2, help="rounds of each worker count (default 2)")
    parser.add_argument("--conditions", type=int, default=6)
    parser.add_argument("--episodes", type=int, default=3, help="episodes per condition (default 3)")
    parser.add_argument("--database-url", help="a PostgreSQL database (default: SQLite in the data dir)")
    args = parser.parse_args()
    cores = sorted(os.sched_getaffinity(0))
    results: dict[int, list[float]] = {1: [], 2: []}
    with tempfile.TemporaryDirectory() as folder:
        data_dir = Path(folder)
        env = {**stack_env(data_dir, free_port(), args.database_url), "REDIS_URL": REDIS_URL,
               "REDIS_KEY_PREFIX": f"simuser-bench-{uuid.uuid4().hex[:8]}:"}  # fmt: skip
        with running_server(env, data_dir / "server.log") as base_url:
            token = create_user(env)
            with httpx.Client(base_url=base_url, headers={"Authorization": f"Bearer {token}"}, timeout=30) as client:
                device = client.post("/api/v1/devices", files={"file": ("six.xml", PANEL_XML.encode())})
                device.raise_for_status()
                for round_index in range(args.rounds):
                    for workers in (1, 2):
                        with ExitStack() as stack:
                            for number in range(workers):
                                pinned = len(cores) >= workers
                                pin = ["taskset", "-c", str(cores[number % len(cores)])] if pinned else []
                                command = [*pin, sys.executable, "-m", "worker", "--hostname", f"bench{number}@%h"]
                                stack.enter_context(running(command, env, data_dir / f"worker{number}.log"))
                            wait_for_workers(client, workers)
                            wall_s = run_study(client, device.json()["id"], args.conditions, args.episodes, round_index)
                        results[workers].append(wall_s)
                        line: dict[str, Any] = {"round": round_index, "workers": workers, "wall_s": round(wall_s, 1)}
                        print(json.dumps(line), flush=True)
    one, two = statistics.median(results[1]), statistics.median(results[2])
    print(json.dumps({"conditions": args.conditions, "episodes": args.episodes, "one_worker_s": round(one, 1),
                      "two_workers_s": round(two, 1), "ratio": round(two / one, 3)}))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
