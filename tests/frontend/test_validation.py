"""The web UI's form checks (frontend/web/js/validate.js) give the API's verdicts: what the API refuses, the form
refuses before sending it, and what the form sends, the API takes. The API's verdict on an evaluation is its body's
schema and the checks against the evaluated user's task (here the shipped pointing user's)."""

from __future__ import annotations

import json
import shutil
import subprocess
from typing import Any

import pytest
from pydantic import ValidationError

from backend.schemas import EvaluateJobIn
from backend.services.jobs import TARGET_SITE_PREFIX
from backend.services.tasks import TaskCatalog, evaluation_errors
from sim.tasks.pointing import TARGET_SITE_PREFIX as TASK_TARGET_SITE_PREFIX
from sim.tasks.pointing import PointingConfig
from tests.backend.conftest import REPO_ROOT
from tests.frontend.api_answers import api_answers

VERDICTS_SCRIPT = REPO_ROOT / "tests" / "frontend" / "js" / "verdicts.mjs"
DEVICE_ID = "0b7a9c3e-58f4-4a44-9a8e-3f1d2c4b5a69"
BASE = {"user": "shipped:pointing", "episodes": 10, "rate_hz": 100.0, "seed": 0}

TASK_PARAMS_OF_AN_EVALUATION: list[dict[str, Any]] = [
    {},
    {"dwell_time_s": 0.2, "targets_per_episode": 3, "iso_target_count": 20},
    {"dwell_time_s": 0},
    {"dwell_time_s": 10.01},
    {"targets_per_episode": 2.5},
    {"targets_per_episode": 1000},
    {"iso_target_count": 1},
    {"target_radius_min_m": 0.1, "target_radius_max_m": 0.1},
    {"target_radius_max_m": 0.04},
    {"target_radius_min_m": 0.2},
    {"plane_depth_m": 0.1},
    {"variant": "iso"},
]

EVALUATE_CASES: list[dict[str, Any]] = [
    BASE,
    {"user": "shipped:pointing"},
    {**BASE, "user": DEVICE_ID},
    {**BASE, "user": "pointing"},
    {**BASE, "user": "shipped:"},
    {**BASE, "user": "shipped:-x"},
    {**BASE, "user": "shipped:" + "a" * 64},
    {**BASE, "user": "shipped:" + "a" * 65},
    *({**BASE, "episodes": value} for value in (0, 1, 1000, 1001, 2.5)),
    *({**BASE, "rate_hz": value} for value in (19.99, 20, 20.5, 500, 500.01, None)),
    *({**BASE, "seed": value} for value in (-1, 0, 2**31 - 1, 2**31)),
    *({**BASE, "variant": value} for value in ("random", "iso", None, "grid", "device")),
    {**BASE, "variant": "device", "device": {"id": DEVICE_ID}},
    {**BASE, "device": {"id": DEVICE_ID, "position_m": [0.55, -0.1, 0], "euler_deg": [0, 0, 0], "target_sites": None}},
    *({**BASE, "device": {"id": DEVICE_ID, "position_m": [x, 0, 0]}} for x in (-2, 2, 2.001, -2.5)),
    {**BASE, "device": {"id": DEVICE_ID, "position_m": [0, 0]}},
    *({**BASE, "device": {"id": DEVICE_ID, "euler_deg": [0, angle, 0]}} for angle in (-360, 360, 360.5)),
    *({**BASE, "task_params": params} for params in TASK_PARAMS_OF_AN_EVALUATION),
    *({**BASE, "device": {"id": DEVICE_ID, "target_sites": sites}} for sites in ([], ["target"], ["a"] * 100)),
    {**BASE, "device": {"id": DEVICE_ID, "target_sites": ["a"] * 101}},
    {**BASE, "device": {"id": "not-an-id"}},
    {**BASE, "device": {"id": DEVICE_ID, "colour": "red"}},
    {**BASE, "episode": 3},
]

#: Site names that form and API refuse: 1 to 200 characters, none a control character (pydantic searches a field's
#: pattern rather than matching it whole, so DevicePlacementIn's is anchored).
STRICTER_SITE_NAMES = ["a\nb", "x" * 201]

TASK_PARAM_CASES: list[dict[str, Any]] = [
    {},
    {"variant": "iso"},
    {"variant": "device"},
    {"targets_per_episode": 1},
    {"targets_per_episode": 0},
    {"target_radius_min_m": 0.05, "target_radius_max_m": 0.05},
    {"target_radius_min_m": 0.06, "target_radius_max_m": 0.05},
    {"target_radius_min_m": 0.0},
    {"dwell_time_s": 0.0},
    {"trial_timeout_s": -1.0},
    {"dwell_time_s": 0.1, "trial_timeout_s": 10.0, "targets_per_episode": 3},
]


#: The tasks as the API learns them.
TASKS = TaskCatalog(timeout_s=60)


def _api_accepts(task: dict[str, Any]) -> bool:
    try:
        job = EvaluateJobIn.model_validate({"kind": "evaluate", "task": task})
    except ValidationError:
        return False
    pointing = TASKS.task("pointing")
    assert pointing is not None
    return not evaluation_errors(job.task, pointing, trained={})


def _pointing_accepts(params: dict[str, Any]) -> bool:
    try:
        PointingConfig(**params)
    except (TypeError, ValueError):
        return False
    return True


@pytest.fixture(scope="module")
def verdicts(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    node = shutil.which("node")
    if node is None:
        pytest.fail("node is not installed; scripts/setup.sh installs it")
    stricter = [{**BASE, "device": {"id": DEVICE_ID, "target_sites": [name]}} for name in STRICTER_SITE_NAMES]
    cases = {
        **api_answers(tmp_path_factory.mktemp("data")),
        "evaluate": [*EVALUATE_CASES, *stricter],
        "task_params": TASK_PARAM_CASES,
    }
    result = subprocess.run(
        [node, str(VERDICTS_SCRIPT)], input=json.dumps(cases), capture_output=True, text=True, timeout=60, check=False
    )
    assert result.returncode == 0, result.stderr
    answer: dict[str, Any] = json.loads(result.stdout)
    return answer


@pytest.mark.parametrize("index", range(len(EVALUATE_CASES)))
def test_the_form_refuses_an_evaluation_exactly_when_the_api_does(verdicts: dict[str, Any], index: int) -> None:
    task = EVALUATE_CASES[index]
    wrong = verdicts["evaluate"][index]
    assert (not wrong) == _api_accepts(task), f"{task}: the form finds {wrong or 'nothing'} wrong"


@pytest.mark.parametrize("index", range(len(TASK_PARAM_CASES)))
def test_the_form_refuses_task_parameters_exactly_when_the_pointing_task_does(
    verdicts: dict[str, Any], index: int
) -> None:
    params = TASK_PARAM_CASES[index]
    wrong = verdicts["task_params"][index]
    assert (not wrong) == _pointing_accepts(params), f"{params}: the form finds {wrong or 'nothing'} wrong"


def test_the_form_refuses_site_names_with_control_characters_or_over_200_characters(
    verdicts: dict[str, Any],
) -> None:
    assert verdicts["evaluate"][len(EVALUATE_CASES) :] == [["target_sites"]] * len(STRICTER_SITE_NAMES)
    for name in STRICTER_SITE_NAMES:
        assert not _api_accepts({**BASE, "device": {"id": DEVICE_ID, "target_sites": [name]}}), repr(name)
    assert _api_accepts({**BASE, "device": {"id": DEVICE_ID, "target_sites": ["x" * 200, "Knöpfe #1"]}})


def test_the_form_ticks_the_sites_the_api_and_the_task_take_as_targets(verdicts: dict[str, Any]) -> None:
    # Written in three places: the tasks' declarations carry it only in prose.
    assert verdicts["target_site_prefix"] == TARGET_SITE_PREFIX == TASK_TARGET_SITE_PREFIX
