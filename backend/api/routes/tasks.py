"""``/api/v1/tasks``: the tasks the platform runs, with their parameters as JSON Schema (what the web form is built
from, and what an evaluation's task_params, variant and device are checked against)."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, status

from backend.api.deps import CurrentUser, TasksDep
from backend.schemas import ErrorOut, TaskListOut
from backend.services.tasks import TasksUnavailable

router = APIRouter(prefix="/tasks", tags=["tasks"])


# Behind a token like the rest of /api/v1: the first request starts `python -m sim.tasks` on the server.
@router.get("", responses={503: {"model": ErrorOut, "description": "The tasks could not be described."}})
def list_tasks(tasks: TasksDep, _user: CurrentUser) -> TaskListOut:
    """Every task by name: its config and the parameters an evaluation may set (JSON Schema: types, defaults,
    ranges, descriptions), its variants and whether it takes a device."""
    try:
        return tasks.describe()
    except TasksUnavailable as error:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, f"{error}; try again later") from error
