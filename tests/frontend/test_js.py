"""The web UI's pure JavaScript modules, under Node's own test runner (tests/frontend/js/*.test.mjs)."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from tests.backend.conftest import REPO_ROOT

JS_TESTS = sorted((REPO_ROOT / "tests" / "frontend" / "js").glob("*.test.mjs"))


def test_the_javascript_unit_tests_pass() -> None:
    node = shutil.which("node")
    if node is None:
        pytest.fail("node is not installed; scripts/setup.sh installs it")
    assert JS_TESTS
    result = subprocess.run(
        [node, "--test", *map(str, JS_TESTS)], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120, check=False
    )
    assert result.returncode == 0, result.stdout[-6000:] + result.stderr[-2000:]
    assert "# fail 0" in result.stdout
