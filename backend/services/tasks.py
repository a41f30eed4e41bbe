"""The tasks the platform runs, as ``python -m sim.tasks`` describes them.

Each task declares its config in ``sim``; its description carries the config and the parameters an evaluation job
may set as JSON Schema (types, defaults, ranges, docs), its variants, and whether it takes a device. The API asks
for it in a child process, so that MuJoCo stays out of the server: once, on first need, then kept for the app's
life.
"""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Sequence

from jsonschema import Draft202012Validator
from jsonschema.exceptions import SchemaError
from pydantic import ValidationError

from backend.schemas import TaskListOut, TaskOut

logger = logging.getLogger(__name__)


class TasksUnavailable(RuntimeError):
    """``python -m sim.tasks`` gave no usable description (it failed, timed out or printed nonsense)."""


def describe_tasks(timeout_s: float, command: Sequence[str] = (sys.executable, "-m", "sim.tasks")) -> TaskListOut:
    """The tasks as ``command`` prints them, checked: every schema in them must be valid JSON Schema.

    Raises `TasksUnavailable` when the command fails, runs past ``timeout_s`` or prints anything else.
    """
    # Its own session, so that a timeout kills the child together with anything it starts.
    with subprocess.Popen(
        list(command), stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
    ) as child:
        try:
            stdout, stderr = child.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(child.pid, signal.SIGKILL)
            child.communicate()
            raise TasksUnavailable(f"the task descriptions did not come within {timeout_s:g} s") from None
    if child.returncode != 0:
        errors = stderr.decode(errors="replace").strip().splitlines()
        logger.error("python -m sim.tasks exited with %s: %s", child.returncode, "\n".join(errors[-20:]))
        raise TasksUnavailable(f"the task descriptions failed (exit status {child.returncode})")
    try:
        described = TaskListOut.model_validate_json(stdout)
        for task in described.tasks:
            Draft202012Validator.check_schema(task.parameters)
            Draft202012Validator.check_schema(task.job_parameters)
    except (ValidationError, SchemaError) as error:
        logger.error("python -m sim.tasks printed an unexpected description: %s", error)
        raise TasksUnavailable("the task descriptions are not as expected") from None
    return described


class TaskCatalog:
    """The tasks' descriptions, asked for once on first need and kept (a failure is not kept: the next need asks
    again). Safe to share between the threads that serve requests."""

    def __init__(self, timeout_s: float, command: Sequence[str] = (sys.executable, "-m", "sim.tasks")) -> None:
        self._timeout_s = timeout_s
        self._command = tuple(command)
        self._lock = threading.Lock()
        self._described: TaskListOut | None = None

    def describe(self) -> TaskListOut:
        """Every task; raises `TasksUnavailable` when they cannot be described."""
        with self._lock:
            if self._described is None:
                self._described = describe_tasks(self._timeout_s, self._command)
            return self._described

    def task(self, name: str) -> TaskOut | None:
        """The task ``name``, or None if there is none so named."""
        return next((task for task in self.describe().tasks if task.name == name), None)
