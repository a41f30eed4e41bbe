"""``python -m worker.supervise``: run ``python -m worker`` and start it again whenever it dies.

A worker that exits without being asked to (killed, out of memory, a crash) is started again after a pause
that doubles with each quick death (``--min-backoff-s`` up to ``--max-backoff-s``) and starts over once a
worker has lived for a minute; its running job resumes through the sweep for lost jobs (`worker.recovery`).
A worker that refuses its settings is not started again: the supervisor exits with its status.

SIGTERM, SIGINT or SIGHUP to the supervisor stops the worker warm (SIGTERM to its main process only): the
running job stops, a training writes its checkpoint, and the job goes back to the queue. More signals while it
stops change nothing, and after ``--stop-timeout-s`` it is killed (its job then resumes from its last periodic
checkpoint). The worker runs in a session of its own, so that a terminal's Ctrl+C reaches it only this way: a
second SIGINT would make Celery's shutdown cold and kill the job. The worker gets SIGTERM too when the
supervisor dies.
"""

from __future__ import annotations

import argparse
import ctypes
import logging
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from types import FrameType

logger = logging.getLogger("worker.supervise")

WORKER_COMMAND = (sys.executable, "-m", "worker")
#: ``python -m worker``'s exit status for settings it refuses (sysexits' EX_CONFIG): a restart would not help.
EXIT_BAD_SETTINGS = 78
#: A worker that lived this long was healthy: the next restart waits only ``min_backoff_s``.
STABLE_AFTER_S = 60.0
_POLL_S = 0.2
_PR_SET_PDEATHSIG = 1
STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m worker.supervise", description=__doc__.splitlines()[0])
    parser.add_argument("--min-backoff-s", type=float, default=1.0, help="first pause before a restart (1)")
    parser.add_argument("--max-backoff-s", type=float, default=60.0, help="longest pause before a restart (60)")
    parser.add_argument(
        "--stop-timeout-s", type=float, default=300.0, help="kill a stopping worker after this long (300)"
    )
    return parser


def _terminate_with_parent() -> Callable[[], None] | None:
    """A ``preexec_fn`` that has Linux send the worker SIGTERM when the supervisor dies, however it dies."""
    if not sys.platform.startswith("linux"):
        return None
    supervisor = os.getpid()
    prctl = ctypes.CDLL(None, use_errno=True).prctl

    def prepare() -> None:
        prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != supervisor:  # it died before the line above
            os.kill(os.getpid(), signal.SIGTERM)

    return prepare


class Supervisor:
    """Keeps one worker process running until it is told to stop."""

    def __init__(
        self,
        command: Sequence[str] = WORKER_COMMAND,
        *,
        min_backoff_s: float = 1.0,
        max_backoff_s: float = 60.0,
        stop_timeout_s: float = 300.0,
    ) -> None:
        self.command = list(command)
        self.min_backoff_s = min_backoff_s
        self.max_backoff_s = max_backoff_s
        self.stop_timeout_s = stop_timeout_s
        self._stop_signal: int | None = None

    def request_stop(self, signum: int, _frame: FrameType | None = None) -> None:
        """The signal handler: remember the first stop signal (the main loop acts on it)."""
        if self._stop_signal is None:
            self._stop_signal = signum

    def run(self) -> int:
        """Start the worker and keep it running; returns once it has stopped for good, with the exit status."""
        for signum in STOP_SIGNALS:
            signal.signal(signum, self.request_stop)
        backoff_s = self.min_backoff_s
        while self._stop_signal is None:
            started = time.monotonic()
            # Its own session: a terminal's repeated Ctrl+C must not reach the worker and make its shutdown cold.
            process = subprocess.Popen(self.command, start_new_session=True, preexec_fn=_terminate_with_parent())
            logger.info("worker started (pid %d)", process.pid)
            code = self._wait(process)
            if self._stop_signal is not None:
                logger.info("worker stopped (exit status %d)", code)
                return 0
            if code == EXIT_BAD_SETTINGS:
                logger.error("the worker refuses its settings (exit status %d); not starting it again", code)
                return code
            lived_s = time.monotonic() - started
            backoff_s = self.min_backoff_s if lived_s >= STABLE_AFTER_S else backoff_s
            logger.warning(
                "worker (pid %d) exited with status %d after %.1f s; starting it again in %g s",
                process.pid,
                code,
                lived_s,
                backoff_s,
            )
            self._sleep(backoff_s)
            backoff_s = min(2 * backoff_s, self.max_backoff_s)
        return 0

    def _wait(self, process: subprocess.Popen[bytes]) -> int:
        """Wait for the worker to exit; once a stop is requested, stop it warm, then kill it after the timeout."""
        deadline: float | None = None
        while True:
            try:
                return process.wait(timeout=_POLL_S)
            except subprocess.TimeoutExpired:
                pass
            if self._stop_signal is not None and deadline is None:
                logger.info(
                    "stopping the worker (pid %d) on %s; its running job stops and goes back to the queue",
                    process.pid,
                    signal.Signals(self._stop_signal).name,
                )
                process.send_signal(signal.SIGTERM)
                deadline = time.monotonic() + self.stop_timeout_s
            elif deadline is not None and time.monotonic() > deadline:
                logger.error("the worker did not stop within %g s; killing it", self.stop_timeout_s)
                os.killpg(process.pid, signal.SIGKILL)
                deadline = float("inf")

    def _sleep(self, duration_s: float) -> None:
        """Sleep, but not past a stop request."""
        deadline = time.monotonic() + duration_s
        while self._stop_signal is None and time.monotonic() < deadline:
            time.sleep(min(_POLL_S, max(0.0, deadline - time.monotonic())))


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    supervisor = Supervisor(
        min_backoff_s=args.min_backoff_s, max_backoff_s=args.max_backoff_s, stop_timeout_s=args.stop_timeout_s
    )
    return supervisor.run()


if __name__ == "__main__":
    raise SystemExit(main())
