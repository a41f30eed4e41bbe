"""The tasks the platform runs, as ``python -m sim.tasks`` describes them, and the checks derived from that.

Each task declares its config in ``sim``; its description carries the config and the parameters an evaluation job
may set as JSON Schema (types, defaults, ranges, docs), its variants, and whether it takes a device. The API asks
for it in a child process, so that MuJoCo stays out of the server: once, on first need, then kept for the app's
life. An evaluation's ``task_params``, ``variant`` and device placement are checked against the description of the
evaluated user's task, so none of its numbers is written again here.
"""

from __future__ import annotations

import logging
import math
import re
import sys
import threading
from collections.abc import Mapping, Sequence
from typing import Any

from jsonschema import Draft202012Validator
from jsonschema.exceptions import SchemaError
from pydantic import ValidationError

from backend.schemas import EvaluateTaskIn, TaskListOut, TaskOut
from backend.services.children import ChildTimedOut, python_module, run_child

logger = logging.getLogger(__name__)

#: Where in an evaluation task each placement field of `DevicePlacementIn` lands in the task's config (the worker
#: makes the same conversion).
PLACEMENT_PARAMETERS = {"position_m": "device_position_m", "euler_deg": "device_euler_deg"}
#: Fields so named bound one range (``target_radius_min_m`` and ``target_radius_max_m``): sim's configs refuse a
#: minimum above its maximum, which JSON Schema cannot say of two fields.
_RANGE_END = re.compile(r"(^|_)min(_|$)")

#: A problem with one field, as pydantic reports it: where (in the evaluation task), what is wrong, the value.
FieldError = dict[str, Any]


class TasksUnavailable(RuntimeError):
    """``python -m sim.tasks`` gave no usable description (it failed, timed out or printed nonsense)."""


def describe_tasks(timeout_s: float, command: Sequence[str] = tuple(python_module("sim.tasks"))) -> TaskListOut:
    """The tasks as ``command`` prints them, checked: every schema in them must be valid JSON Schema.

    Raises `TasksUnavailable` when the command fails, runs past ``timeout_s`` or prints anything else.
    """
    try:
        child = run_child(command, timeout_s=timeout_s)
    except ChildTimedOut:
        raise TasksUnavailable(f"the task descriptions did not come within {timeout_s:g} s") from None
    if child.returncode != 0:
        errors = child.stderr_lines()
        logger.error("python -m sim.tasks exited with %s: %s", child.returncode, "\n".join(errors[-20:]))
        raise TasksUnavailable(f"the task descriptions failed (exit status {child.returncode})")
    try:
        described = TaskListOut.model_validate_json(child.stdout)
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


def takes(task: TaskOut, field: str) -> bool:
    """Whether an evaluation of a user of ``task`` may set the evaluation task's ``field`` at all."""
    if field == "variant":
        return bool(task.variants)
    if field == "device":
        return task.takes_devices
    if field == "task_params":
        return bool(task.job_parameters.get("properties"))
    return True


def _schema_errors(validator: Draft202012Validator, value: Any, where: tuple[str | int, ...]) -> list[FieldError]:
    errors: list[FieldError] = []
    for error in sorted(validator.iter_errors(value), key=lambda error: [str(part) for part in error.path]):
        loc = (*where, *error.path)
        if error.validator == "additionalProperties" and isinstance(error.instance, dict):
            allowed = error.schema.get("properties", {})
            listed = ", ".join(allowed) or "none"
            errors.extend(
                {
                    "type": "unknown_parameter",
                    "loc": (*loc, key),
                    "msg": f"not a parameter an evaluation may set; those are: {listed}",
                    "input": error.instance[key],
                }
                for key in error.instance
                if key not in allowed
            )
        else:
            errors.append({"type": str(error.validator), "loc": loc, "msg": error.message, "input": error.instance})
    return errors


def _range_errors(
    properties: Mapping[str, Any], merged: Mapping[str, Any], asked: Mapping[str, Any]
) -> list[FieldError]:
    """A range's ends out of order, where the request set one of them (the trained user's own are sim's to judge)."""
    errors = []
    for low in properties:
        high = _RANGE_END.sub(r"\1max\2", low, count=1)
        if high == low or high not in properties or not ({low, high} & set(asked)):
            continue
        low_value, high_value = merged.get(low), merged.get(high)
        if isinstance(low_value, int | float) and isinstance(high_value, int | float) and low_value > high_value:
            errors.append(
                {
                    "type": "range_order",
                    "loc": ("task_params", high if high in asked else low),
                    "msg": f"{low} must not exceed {high} ({low_value:g} > {high_value:g})",
                    "input": asked.get(high, asked.get(low)),
                }
            )
    return errors


def defaults(schema: Mapping[str, Any]) -> dict[str, Any]:
    """The default of every property of the object schema ``schema`` that has one."""
    return {name: item["default"] for name, item in schema.get("properties", {}).items() if "default" in item}


def job_parameter_errors(task: TaskOut, asked: Mapping[str, Any], trained: Mapping[str, Any]) -> list[FieldError]:
    """What is wrong with an evaluation's ``task_params`` (``asked``) for a user of ``task`` trained with the task
    parameters ``trained``: each against the task's job parameters' schema, and every range with its ends in
    order once merged with the trained user's values and the defaults."""
    errors = _schema_errors(Draft202012Validator(task.job_parameters), dict(asked), ("task_params",))
    if errors:
        return errors
    merged = {**defaults(task.parameters), **trained, **asked}
    return _range_errors(task.job_parameters.get("properties", {}), merged, asked)


def placement_errors(task: TaskOut, device: Mapping[str, Any]) -> list[FieldError]:
    """Where a device placement (`DevicePlacementIn` as JSON) lies outside the bounds of ``task``'s config."""
    properties = task.parameters.get("properties", {})
    errors = []
    for field, parameter in PLACEMENT_PARAMETERS.items():
        value = device.get(field)
        if value is not None:
            validator = Draft202012Validator(properties.get(parameter, {}))
            errors.extend(_schema_errors(validator, list(value), ("device", field)))
    return errors


def evaluation_errors(task: EvaluateTaskIn, described: TaskOut, trained: Mapping[str, Any]) -> list[FieldError]:
    """What is wrong with an evaluation ``task`` of a user of ``described`` trained with task parameters ``trained``:
    its variant, its device placement and its task parameters, as that task declares them."""
    errors: list[FieldError] = []
    if task.variant is not None and task.variant not in described.variants:
        listed = ", ".join(described.variants)
        errors.append(
            {
                "type": "enum",
                "loc": ("variant",),
                "msg": f"must be one of the {described.name} task's variants: {listed}",
                "input": task.variant,
            }
        )
    if task.device is not None:
        errors.extend(placement_errors(described, task.device.model_dump(mode="json")))
    errors.extend(job_parameter_errors(described, task.task_params, trained))
    return errors


def resolved_task_params(described: TaskOut, asked: Mapping[str, Any]) -> dict[str, Any]:
    """``asked`` (already checked) with whole numbers of integer parameters as integers: JSON Schema takes 3.0 for
    an integer, sim's config does not."""
    properties = described.job_parameters.get("properties", {})

    def resolved(name: str, value: Any) -> Any:
        integer = properties.get(name, {}).get("type") == "integer"
        return int(value) if integer and isinstance(value, float) and math.isfinite(value) else value

    return {name: resolved(name, value) for name, value in asked.items()}


def resolved_placement(described: TaskOut, device: Mapping[str, Any]) -> dict[str, Any]:
    """A device placement (`DevicePlacementIn` as JSON) with the task's default position and orientation where
    it gives none."""
    properties = described.parameters.get("properties", {})
    resolved = dict(device)
    for field, parameter in PLACEMENT_PARAMETERS.items():
        if resolved.get(field) is None:
            if "default" not in properties.get(parameter, {}):
                raise TasksUnavailable(f"the {described.name} task takes devices but declares no default {parameter}")
            resolved[field] = properties[parameter]["default"]
    return resolved
