"""``GET /healthz``: liveness and database reachability, for load balancers and start-up scripts."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, status

from backend.api.deps import SessionDep
from backend.schemas import ErrorOut, HealthOut
from backend.services.health import DatabaseUnavailable, check_database

router = APIRouter(tags=["health"])


@router.get("/healthz", responses={503: {"model": ErrorOut}})
def healthz(session: SessionDep) -> HealthOut:
    """200 when the server runs and its database answers, 503 otherwise."""
    try:
        check_database(session)
    except DatabaseUnavailable as error:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, str(error)) from error
    return HealthOut()
