"""``GET /healthz``: database reachability and worker liveness, for monitors, load balancers and start-up scripts."""

from __future__ import annotations

from fastapi import APIRouter, Response, status

from backend.api.deps import SessionDep, SettingsDep
from backend.schemas import HealthOut, HealthState, PlatformState
from backend.services.health import DatabaseUnavailable, NoWorkerAlive, check_database, check_workers

router = APIRouter(tags=["health"])


@router.get("/healthz", responses={503: {"model": HealthOut, "description": "The database or every worker is down."}})
def healthz(session: SessionDep, settings: SettingsDep, response: Response) -> HealthOut:
    """200 when the database answers and a worker was alive within ``WORKER_DOWN_AFTER_S``; 503 otherwise, with
    the parts that are down. The API itself answers either way: ``database: ok`` means it serves requests."""
    problems: list[str] = []
    database: HealthState = "ok"
    worker: HealthState = "ok"
    workers = 0
    try:
        check_database(session)
    except DatabaseUnavailable as error:
        database = "down"
        problems.append(str(error))
    try:
        workers = check_workers(settings.artifacts_dir, settings.worker_down_after_s)
    except NoWorkerAlive as error:
        worker = "down"
        problems.append(str(error))
    overall: PlatformState = "down" if database == "down" else "degraded" if worker == "down" else "ok"
    if overall != "ok":
        response.status_code = status.HTTP_503_SERVICE_UNAVAILABLE
    return HealthOut(
        status=overall, database=database, worker=worker, workers=workers, detail="; ".join(problems) or None
    )
