"""``python -m sim.check_config``, the child process in which the API checks a training config."""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Any

from sim.check_config import ERROR_PREFIX


def check(stdin: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "sim.check_config"], input=stdin, capture_output=True, text=True, timeout=120
    )


def test_a_good_config_comes_back_resolved() -> None:
    result = check(json.dumps({"training": {"total_steps": 256}}))
    assert result.returncode == 0, result.stderr
    resolved: dict[str, Any] = json.loads(result.stdout)
    assert resolved["training"]["total_steps"] == 256
    # Every default is filled in.
    assert resolved["task"] == "pointing" and "ppo" in resolved


def test_a_bad_config_is_refused_in_one_line() -> None:
    result = check(json.dumps({"ppo": {"n_env": 4}}))
    assert result.returncode == 1
    assert result.stderr.startswith(ERROR_PREFIX) and "unknown key(s) ['n_env'] in [ppo]" in result.stderr
    assert result.stdout == ""


def test_input_that_is_not_a_json_object_is_refused() -> None:
    assert check("[1, 2]").stderr == f"{ERROR_PREFIX}the config must be a JSON object\n"
    assert check("{").stderr.startswith(f"{ERROR_PREFIX}the config is not valid JSON: ")
