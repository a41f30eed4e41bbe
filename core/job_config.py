"""What a job's config as a request sends it may hold: the rule the API applies at submission and the worker
again before it runs the job (a job stored before the rule, or written to the database by other means)."""

from __future__ import annotations

import math
from typing import Any

#: Config keys so named would name a file or folder on the server; the API names resources by id instead.
PATH_KEY_SUFFIXES = ("_path", "_dir", "_file", "_folder")


def request_problems(value: Any, where: str = "task") -> list[str]:
    """What a request's config may not hold, one line each: numbers that are not finite, and keys that name
    a server file (``*_path`` and the like) anywhere in its tables and arrays."""
    if isinstance(value, float) and not math.isfinite(value):
        return [f"{where} must be a finite number, not {value}"]
    if isinstance(value, dict):
        problems = []
        for key, item in value.items():
            if isinstance(key, str) and key.endswith(PATH_KEY_SUFFIXES):
                problems.append(
                    f"{where}.{key}: the API takes no server paths; name a device by its id "
                    "(an evaluation's task.device.id) and a starting user as 'shipped:<name>' or a training job's id"
                )
            else:
                problems.extend(request_problems(item, f"{where}.{key}"))
        return problems
    if isinstance(value, list):
        return [problem for i, item in enumerate(value) for problem in request_problems(item, f"{where}[{i}]")]
    return []
