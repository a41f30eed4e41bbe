"""Task parameters as JSON Schema, derived from the config dataclasses (`sim.schema`, ``python -m sim.tasks``)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import jsonschema
import pytest

from sim.tasks import TASKS, describe_tasks
from sim.tasks.pointing import PointingConfig


def test_every_task_is_described_with_valid_schemas_that_accept_its_defaults() -> None:
    described = {task["name"]: task for task in describe_tasks()}
    assert set(described) == set(TASKS)
    for name, task in described.items():
        jsonschema.Draft202012Validator.check_schema(task["parameters"])
        defaults = {key: value["default"] for key, value in task["parameters"]["properties"].items()}
        jsonschema.validate(defaults, task["parameters"])
        # The defaults are the config's own: the schema and the dataclass agree.
        assert defaults == json.loads(json.dumps(dataclasses.asdict(TASKS[name].config_class())))


def test_the_pointing_schema_carries_ranges_docs_and_variants() -> None:
    (pointing,) = [task for task in describe_tasks() if task["name"] == "pointing"]
    dwell = pointing["parameters"]["properties"]["dwell_time_s"]
    assert dwell == {
        "type": "number",
        "exclusiveMinimum": 0,
        "maximum": 10,
        "default": 0.5,
        "description": "Time the fingertip must stay inside a target to hit it.",
    }
    position = pointing["parameters"]["properties"]["device_position_m"]
    assert (position["minItems"], position["items"]["maximum"], position["default"]) == (3, 2, [0.55, -0.10, 0.0])
    assert pointing["variants"] == ["random", "iso", "device"] and pointing["takes_devices"]
    assert pointing["env_id"] == "sim/Pointing-v0"
    job = pointing["job_parameters"]
    assert "device_path" not in job["properties"] and "dwell_time_s" in job["properties"]
    with pytest.raises(jsonschema.ValidationError, match="0 is less than or equal to the minimum of 0"):
        jsonschema.validate({"dwell_time_s": 0}, job)
    with pytest.raises(jsonschema.ValidationError, match="Additional properties are not allowed"):
        jsonschema.validate({"hit_bonus": 1.0}, job)


def test_a_schema_range_is_the_configs_own() -> None:
    schema = describe_tasks()[1]["parameters"]["properties"]["trial_timeout_s"]
    too_long = schema["maximum"] * 1.01
    with pytest.raises(ValueError, match="trial_timeout_s"):
        PointingConfig(trial_timeout_s=too_long)
    PointingConfig(trial_timeout_s=schema["maximum"])


def test_python_m_sim_tasks_prints_the_descriptions() -> None:
    printed = subprocess.run([sys.executable, "-m", "sim.tasks"], capture_output=True, check=True, timeout=120)
    assert json.loads(printed.stdout) == {"tasks": json.loads(json.dumps(describe_tasks()))}
