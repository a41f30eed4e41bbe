"""Latency of ``GET /api/v1/jobs`` for a user with many jobs, against a real server on loopback.

Makes a fresh data dir (SQLite in it, or ``--database-url``, an empty database), a user and their jobs written
straight through the backend's models (no worker), starts ``python -m backend serve`` on a free port, sends
sequential requests per scenario and prints one JSON line each: p50/p95/p99 latency in ms and requests/s.

    .venv/bin/python scripts/load_jobs.py [--database-url postgresql://root@127.0.0.1:5432/NAME]
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import tempfile
import time
from collections.abc import Sequence
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import httpx
from local_stack import free_port, running_server, stack_env
from sqlalchemy import make_url

from backend.services.users import create_user
from core.db import create_db_engine, create_session_factory, upgrade_database
from core.models import Job, JobKind, JobStatus
from core.settings import Settings

#: Query parameters of each scenario, by name.
SCENARIOS: dict[str, dict[str, str]] = {
    "default": {},
    "status=succeeded": {"status": "succeeded"},
    "status=cancelling": {"status": "cancelling"},
}
WARMUP_REQUESTS = 20


def insert_jobs(settings: Settings, count: int) -> str:
    """Migrate the database, create a user with ``count`` jobs of mixed kinds and statuses; return their token."""
    upgrade_database(settings)
    engine = create_db_engine(settings)
    try:
        with create_session_factory(engine)() as session:
            new_user = create_user(session, "load")
            start = datetime.now(UTC) - timedelta(seconds=count)
            statuses = itertools.cycle(JobStatus)
            kinds = itertools.cycle(JobKind)
            jobs = []
            for index in range(count):
                status, kind = next(statuses), next(kinds)
                created = start + timedelta(seconds=index)
                # Every other cancelled job is still cancelling: its worker has not stopped yet.
                finished = status in (JobStatus.SUCCEEDED, JobStatus.FAILED) or (
                    status is JobStatus.CANCELLED and index % 2 == 0
                )
                jobs.append(
                    Job(
                        owner_id=new_user.user.id,
                        kind=kind.value,
                        status=status.value,
                        config={"user": "shipped:pointing", "episodes": 10},
                        created_at=created,
                        started_at=None if status is JobStatus.QUEUED else created,
                        finished_at=created + timedelta(seconds=1) if finished else None,
                    )
                )
            session.add_all(jobs)
            session.commit()
    finally:
        engine.dispose()
    return new_user.token


def percentile_ms(sorted_s: Sequence[float], percent: int) -> float:
    """The ``percent``-th percentile of sorted durations in seconds, in ms."""
    return round(statistics.quantiles(sorted_s, n=100, method="inclusive")[percent - 1] * 1000, 2)


def measure(client: httpx.Client, params: dict[str, str], requests: int) -> dict[str, Any]:
    """Latency percentiles and throughput of ``requests`` sequential ``GET /api/v1/jobs`` with ``params``."""
    for _ in range(WARMUP_REQUESTS):
        client.get("/api/v1/jobs", params=params).raise_for_status()
    durations = []
    started = time.perf_counter()
    for _ in range(requests):
        before = time.perf_counter()
        response = client.get("/api/v1/jobs", params=params)
        durations.append(time.perf_counter() - before)
        response.raise_for_status()
    elapsed = time.perf_counter() - started
    total = response.json()["total"]
    durations.sort()
    return {
        "requests": requests,
        "total_matching": total,
        "p50_ms": percentile_ms(durations, 50),
        "p95_ms": percentile_ms(durations, 95),
        "p99_ms": percentile_ms(durations, 99),
        "requests_per_s": round(requests / elapsed, 1),
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--database-url", default="", help="an empty database; default: SQLite in the data dir")
    parser.add_argument("--jobs", type=int, default=1000, help="job rows to insert")
    parser.add_argument("--requests", type=int, default=500, help="sequential requests per scenario")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="simuser-load-") as tmp:
        data_dir = Path(tmp)
        env = stack_env(data_dir, free_port(), args.database_url or None)
        settings = Settings(simuser_data_dir=data_dir, database_url=args.database_url)
        database = make_url(settings.database_url).get_backend_name()
        token = insert_jobs(settings, args.jobs)
        with (
            running_server(env, data_dir / "server.log") as base_url,
            httpx.Client(base_url=base_url, headers={"Authorization": f"Bearer {token}"}, timeout=30) as client,
        ):
            for scenario, params in SCENARIOS.items():
                result = measure(client, params, args.requests)
                print(json.dumps({"database": database, "jobs": args.jobs, "scenario": scenario, **result}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
