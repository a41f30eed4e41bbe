"""The web UI's pure JavaScript modules, under Node's own test runner (tests/frontend/js/*.test.mjs), with the
API's answers the form is built from in the file API_ANSWERS names."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from tests.backend.conftest import REPO_ROOT
from tests.frontend.api_answers import api_answers

JS_TESTS = sorted((REPO_ROOT / "tests" / "frontend" / "js").glob("*.test.mjs"))


def test_the_javascript_unit_tests_pass(tmp_path: Path) -> None:
    node = shutil.which("node")
    if node is None:
        pytest.fail("node is not installed; scripts/setup.sh installs it")
    assert JS_TESTS
    answers = tmp_path / "api-answers.json"
    answers.write_text(json.dumps(api_answers(tmp_path / "data")))
    result = subprocess.run(
        [node, "--test", *map(str, JS_TESTS)],
        cwd=REPO_ROOT,
        env={**os.environ, "API_ANSWERS": str(answers)},
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stdout[-6000:] + result.stderr[-2000:]
    assert "# fail 0" in result.stdout
