"""A study's plan: listed conditions and grids expand into evaluations with the study's seed; bad plans say
what is wrong."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from sim.studies.spec import MAX_CONDITIONS, StudyError, expand

BASE = {"user": "shipped:pointing", "episodes": 10, "seed": 7, "device": {"id": "d1", "position_m": [0.5, -0.1, 0.0]}}


def test_listed_conditions_override_the_base_and_share_its_seed() -> None:
    plan = expand(
        {
            **BASE,
            "task_params": {"dwell_time_s": 0.5},
            "conditions": [
                {"name": "upright"},
                {"name": "desk", "device": {"euler_deg": [0, 45, 0]}, "task_params": {"dwell_time_s": 0.3}},
            ],
            "baseline": "upright",
        }
    )
    upright, desk = plan.conditions
    assert (upright.name, desk.name, plan.baseline) == ("upright", "desk", "upright")
    assert desk.evaluation["device"] == {"id": "d1", "position_m": [0.5, -0.1, 0.0], "euler_deg": [0, 45, 0]}
    assert desk.evaluation["task_params"] == {"dwell_time_s": 0.3}
    assert upright.evaluation["task_params"] == {"dwell_time_s": 0.5}
    assert {c.evaluation["seed"] for c in plan.conditions} == {7}
    # The base is not changed by a condition's overrides.
    assert "euler_deg" not in upright.evaluation["device"]


def test_a_grid_expands_into_every_combination_with_its_values_as_parameters() -> None:
    plan = expand({**BASE, "grid": {"device.position_m.forward": [0.4, 0.6], "device.euler_deg.y": [0, 30, 45]}},
                  task_defaults={"device_euler_deg": [0.0, 0.0, 0.0]})  # fmt: skip
    assert len(plan.conditions) == 6
    first, last = plan.conditions[0], plan.conditions[-1]
    assert first.name == "forward=0.4 y=0" and last.name == "forward=0.6 y=45"
    assert last.evaluation["device"]["position_m"] == [0.6, -0.1, 0.0]
    assert last.evaluation["device"]["euler_deg"] == [0.0, 45.0, 0.0]
    assert last.parameters == {"device.position_m.forward": 0.6, "device.euler_deg.y": 45.0}


def test_listed_conditions_are_each_swept_over_the_grid() -> None:
    plan = expand({**BASE, "conditions": [{"name": "a"}, {"name": "b", "user": "shipped:other"}],
                   "grid": {"task_params.target_radius_min_m": [0.01, 0.02]}})  # fmt: skip
    assert [c.name for c in plan.conditions] == [
        "a target_radius_min_m=0.01", "a target_radius_min_m=0.02",
        "b target_radius_min_m=0.01", "b target_radius_min_m=0.02",
    ]  # fmt: skip
    assert plan.conditions[3].evaluation["user"] == "shipped:other"
    assert plan.conditions[3].evaluation["task_params"] == {"target_radius_min_m": 0.02}


@pytest.mark.parametrize(
    ("study", "message"),
    [
        ({"conditions": [{"name": "a"}, {"name": "b"}]}, "user: name the user"),
        ({**BASE}, "needs [[conditions]] or a [grid]"),
        ({**BASE, "conditions": [{"name": "a"}]}, "at least two conditions"),
        ({**BASE, "conditions": [{"name": "a"}, {"name": "a"}]}, "two conditions are named 'a'"),
        ({**BASE, "conditions": [{"name": "a", "seed": 3}, {"name": "b"}]}, "every condition runs the study's seed"),
        ({**BASE, "conditions": [{"name": "a", "colour": 1}, {"name": "b"}]}, "unknown key 'colour'"),
        ({**BASE, "grid": {"device.position_m.sideways": [0.1, 0.2]}}, "unknown axis 'device.position_m.sideways'"),
        ({**BASE, "grid": {"task_params.dwell_time_s": [0.5, float("nan")]}}, "is not a finite number"),
        ({**BASE, "grid": {"task_params.dwell_time_s": [0.5, 0.5]}}, "lists a value twice"),
        ({"user": "shipped:pointing", "grid": {"device.euler_deg.y": [0, 45]}}, "the study has none: set device.id"),
        ({**BASE, "grid": {"task_params.seed_like": list(range(MAX_CONDITIONS + 1))}}, "a study runs at most 64"),
        ({**BASE, "grid": {"task_params.x": [1, 2]}, "baseline": "nope"}, "baseline 'nope' is none of the conditions"),
        ({**BASE, "grid": {"task_params.x": [1, 2]}, "colour": "red"}, "unknown key 'colour'"),
    ],
)
def test_a_bad_study_is_refused_naming_what_is_wrong(study: dict, message: str) -> None:
    with pytest.raises(StudyError, match=message.replace("[", r"\[").replace("(", r"\(")):
        expand(study)


def test_the_planner_command_prints_the_plan_or_one_error_line() -> None:
    command = [sys.executable, "-m", "sim.studies.spec"]
    good = {"study": {**BASE, "grid": {"task_params.dwell_time_s": [0.3, 0.5]}}}
    done = subprocess.run(command, input=json.dumps(good), capture_output=True, text=True, check=True)
    plan = json.loads(done.stdout)
    assert [c["name"] for c in plan["conditions"]] == ["dwell_time_s=0.3", "dwell_time_s=0.5"]
    bad = subprocess.run(command, input=json.dumps({"study": BASE}), capture_output=True, text=True)
    assert bad.returncode == 1
    assert bad.stderr.strip().splitlines()[-1].startswith("simuser: error: a study needs")
