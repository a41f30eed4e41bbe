"""Running one of `sim`'s checkers in a child process: the API learns what MuJoCo says without loading it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass


class ChildTimedOut(RuntimeError):
    """The child ran past its time limit and was killed with everything it started."""


@dataclass(frozen=True)
class ChildResult:
    returncode: int
    stdout: bytes
    stderr: bytes

    def stderr_lines(self) -> list[str]:
        return self.stderr.decode(errors="replace").strip().splitlines()


def python_module(module: str, *args: str) -> list[str]:
    """The command ``python -m module args`` with this interpreter."""
    return [sys.executable, "-m", module, *args]


def run_child(command: Sequence[str], *, stdin: bytes | None = None, timeout_s: float) -> ChildResult:
    """``command`` fed ``stdin``, its output once it exits; `ChildTimedOut` after ``timeout_s``."""
    # Its own session, so that a timeout kills the child together with anything it starts.
    with subprocess.Popen(
        list(command),
        stdin=subprocess.PIPE if stdin is not None else subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    ) as child:
        try:
            stdout, stderr = child.communicate(stdin, timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(child.pid, signal.SIGKILL)
            child.communicate()
            raise ChildTimedOut(f"{' '.join(command[1:3])} ran past {timeout_s:g} s") from None
    return ChildResult(child.returncode, stdout, stderr)
