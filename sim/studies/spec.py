"""A design study's plan: its conditions, listed or swept over a grid, each a full evaluation.

A study file (TOML for ``simuser study``, JSON for ``POST /api/v1/studies``) holds, at its top level, the
evaluation every condition starts from (the keys of ``simuser evaluate``'s job: ``user``, ``episodes``,
``seed``, ``rate_hz``, ``variant``, ``task_params``, ``device``), then::

    baseline = "upright"                # optional: compare every condition with this one
    [[conditions]]                      # optional: named variants, each overriding some of those keys
    name = "upright"
    device = { position_m = [0.5, -0.1, 0.0] }
    [grid]                              # optional: a sweep, every combination of these values
    "device.position_m.forward" = [0.4, 0.5, 0.6]
    "device.euler_deg.y" = [0, 45]
    "task_params.target_radius_min_m" = [0.01, 0.02]

With both, every listed condition is swept over the grid. Every condition gets the study's ``seed``, so
condition A and B meet the same episode seeds (a paired design; matched trials see the same targets where
the layouts allow). :func:`expand` returns the conditions; ``python -m sim.studies.spec`` prints them as
JSON for a study on stdin, the API's way to plan one without importing the simulator.
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import re
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from sim.check_config import ERROR_PREFIX

#: A study of more conditions than this is refused: each is a full evaluation.
MAX_CONDITIONS = 64
#: The keys of the evaluation a condition is (as ``simuser evaluate`` and the API's evaluation job take them).
EVALUATION_KEYS = ("user", "episodes", "seed", "rate_hz", "variant", "task_params", "device")
#: The study's own keys, beside those.
STUDY_KEYS = ("name", "conditions", "grid", "baseline")
#: The components of a device placement's vectors, as grid axes name them.
VECTOR_AXES = {"position_m": ("forward", "left", "up"), "euler_deg": ("x", "y", "z")}
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9 _.,=+-]{0,99}")
_TASK_PARAM = re.compile(r"[a-z][a-z0-9_]{0,63}")


class StudyError(ValueError):
    """The study cannot be planned as written; the message names the field and says how to fix it."""


@dataclass(frozen=True)
class Condition:
    """One condition: its name, the evaluation it runs, and the grid values that set it apart (for heatmaps)."""

    name: str
    evaluation: dict[str, Any]
    parameters: dict[str, float] = field(default_factory=dict)

    def to_mapping(self) -> dict[str, Any]:
        return {"name": self.name, "evaluation": self.evaluation, "parameters": self.parameters}


@dataclass(frozen=True)
class StudyPlan:
    """A study expanded: its name, conditions and the condition comparisons are made against (or None: all
    pairs)."""

    name: str
    conditions: tuple[Condition, ...]
    baseline: str | None

    def to_mapping(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "baseline": self.baseline,
            "conditions": [condition.to_mapping() for condition in self.conditions],
        }


def _merged(base: dict[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``overrides`` on top; ``task_params`` and ``device`` merge key by key."""
    merged = copy.deepcopy(base)
    for key, value in overrides.items():
        if key in ("task_params", "device") and isinstance(value, Mapping) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **copy.deepcopy(dict(value))}
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def _axis_setter(axis: str) -> tuple[str, str, int | None]:
    """Where a grid axis writes: (``task_params`` or ``device``, the key, the vector component or None)."""
    parts = axis.split(".")
    if len(parts) == 2 and parts[0] == "task_params" and _TASK_PARAM.fullmatch(parts[1]):
        return "task_params", parts[1], None
    if len(parts) == 3 and parts[0] == "device" and parts[1] in VECTOR_AXES and parts[2] in VECTOR_AXES[parts[1]]:
        return "device", parts[1], VECTOR_AXES[parts[1]].index(parts[2])
    choices = ", ".join(f"device.{vector}.{name}" for vector, names in VECTOR_AXES.items() for name in names)
    raise StudyError(f"grid: unknown axis {axis!r}; sweep 'task_params.<name>' or one of {choices}")


def _set_axis(evaluation: dict[str, Any], axis: str, value: float, defaults: Mapping[str, Any]) -> None:
    _section, key, component = _axis_setter(axis)
    if component is None:
        evaluation.setdefault("task_params", {})[key] = value
        return
    device = evaluation.get("device")
    if not isinstance(device, dict):
        raise StudyError(f"grid: axis {axis!r} moves the device, but the study has none: set device.id")
    vector = device.get(key)
    if vector is None:
        vector = list(defaults.get(f"device_{key}", (0.0, 0.0, 0.0)))
    if not isinstance(vector, list) or len(vector) != 3:
        raise StudyError(f"device.{key} must be three numbers, not {vector!r}")
    vector = list(vector)
    vector[component] = value
    device[key] = vector


def _grid(raw: object) -> list[tuple[str, list[float]]]:
    if raw is None:
        return []
    if not isinstance(raw, Mapping) or not raw:
        raise StudyError("grid must be a table of axes, each a list of values, e.g. 'device.euler_deg.y' = [0, 45]")
    axes = []
    for axis, values in raw.items():
        _axis_setter(str(axis))
        if not isinstance(values, list) or not values:
            raise StudyError(f"grid.{axis} must be a non-empty list of numbers")
        for value in values:
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise StudyError(f"grid.{axis}: {value!r} is not a finite number")
        if len(set(values)) != len(values):
            raise StudyError(f"grid.{axis} lists a value twice")
        axes.append((str(axis), [float(value) for value in values]))
    return axes


def _cell_name(cell: Mapping[str, float]) -> str:
    return " ".join(f"{axis.rsplit('.', 1)[-1]}={value:g}" for axis, value in cell.items())


def _listed(raw: object) -> list[tuple[str, dict[str, Any]]]:
    if raw is None:
        return []
    if not isinstance(raw, list) or not raw:
        raise StudyError("conditions must be a non-empty list of tables, each with a name")
    listed = []
    for index, entry in enumerate(raw):
        if not isinstance(entry, Mapping):
            raise StudyError(f"conditions[{index}] must be a table with a name and the keys it changes")
        name = entry.get("name")
        if not isinstance(name, str) or not _NAME.fullmatch(name):
            raise StudyError(
                f"conditions[{index}].name must be 1-100 letters, digits, spaces or _.,=+- (starting with a letter "
                f"or digit), not {name!r}"
            )
        unknown = sorted(set(entry) - set(EVALUATION_KEYS) - {"name"})
        if unknown:
            raise StudyError(
                f"conditions[{index}] ({name!r}): unknown key {unknown[0]!r}; a condition changes "
                f"{', '.join(EVALUATION_KEYS[:-2])}, task_params or device"
            )
        if "seed" in entry:
            raise StudyError(
                f"conditions[{index}] ({name!r}): every condition runs the study's seed (a paired design); "
                "set seed once, at the top"
            )
        listed.append((name, {key: value for key, value in entry.items() if key != "name"}))
    return listed


def expand(study: Mapping[str, Any], task_defaults: Mapping[str, Any] | None = None) -> StudyPlan:
    """The conditions of ``study``; `StudyError` naming what is wrong. ``task_defaults`` (the task config's
    defaults, e.g. ``device_position_m``) fill in a vector that a grid axis changes one component of."""
    if not isinstance(study, Mapping):
        raise StudyError("a study is a table (TOML) or an object (JSON)")
    unknown = sorted(set(study) - set(EVALUATION_KEYS) - set(STUDY_KEYS))
    if unknown:
        raise StudyError(f"unknown key {unknown[0]!r}; a study has {', '.join(STUDY_KEYS + EVALUATION_KEYS)}")
    name = study.get("name", "study")
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise StudyError(f"name must be 1-100 letters, digits, spaces or _.,=+-, not {name!r}")
    base = {key: copy.deepcopy(study[key]) for key in EVALUATION_KEYS if key in study}
    if "user" not in base:
        raise StudyError("user: name the user every condition evaluates (e.g. 'shipped:pointing'), at the top")
    listed, axes = _listed(study.get("conditions")), _grid(study.get("grid"))
    if not listed and not axes:
        raise StudyError("a study needs [[conditions]] or a [grid] (or both): at least two conditions to compare")
    defaults = task_defaults or {}
    conditions = []
    for listed_name, overrides in listed or [("", {})]:
        for values in itertools.product(*(values for _, values in axes)) if axes else [()]:
            cell = {axis: value for (axis, _), value in zip(axes, values, strict=True)}
            evaluation = _merged(base, overrides)
            for axis, value in cell.items():
                _set_axis(evaluation, axis, value, defaults)
            label = " ".join(part for part in (listed_name, _cell_name(cell)) if part)
            conditions.append(Condition(label, evaluation, cell))
    names = [condition.name for condition in conditions]
    duplicated = sorted({n for n in names if names.count(n) > 1})
    if duplicated:
        raise StudyError(f"two conditions are named {duplicated[0]!r}; give each a name of its own")
    if len(conditions) < 2:
        raise StudyError("a study compares at least two conditions; add one or a grid axis with two values")
    if len(conditions) > MAX_CONDITIONS:
        raise StudyError(f"{len(conditions)} conditions; a study runs at most {MAX_CONDITIONS}: sweep fewer values")
    baseline = study.get("baseline")
    if baseline is not None and baseline not in names:
        raise StudyError(f"baseline {baseline!r} is none of the conditions: {', '.join(names[:8])}")
    return StudyPlan(name, tuple(conditions), baseline)


def main() -> int:
    """Read a study (JSON) on stdin, print its plan (JSON); a bad study: one ``simuser: error:`` line, status 1."""
    try:
        study = json.load(sys.stdin)
        plan = expand(study.get("study", {}), study.get("task_defaults")) if isinstance(study, dict) else None
        if plan is None:
            raise StudyError("give a JSON object with the study under 'study'")
    except (json.JSONDecodeError, StudyError) as error:
        print(f"{ERROR_PREFIX}{error}", file=sys.stderr)
        return 1
    json.dump(plan.to_mapping(), sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
