"""The versioned REST API: every resource router under ``/api/v1``."""

from fastapi import APIRouter

from backend.api.routes import devices, jobs, replay, studies, tasks, users

API_PREFIX = "/api/v1"
api_router = APIRouter(prefix=API_PREFIX)
api_router.include_router(devices.router)
api_router.include_router(jobs.router)
api_router.include_router(studies.router)
api_router.include_router(tasks.router)
api_router.include_router(users.router)
api_router.include_router(replay.router)
