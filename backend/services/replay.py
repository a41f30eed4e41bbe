"""Replays: which jobs can be replayed, and the viewer processes that show them.

A viewer is ``python -m frontend.viewer`` (MuJoCo and Viser live there, never in the server) on a port of
127.0.0.1 that it picks itself and announces on stdout. The `ReplayManager` starts one per job on demand,
reuses it while it runs, and knows it by an unguessable token, which is the only way into it: through the
proxy, and on the viewer's own port, which answers only requests carrying the token (the proxy adds it; the
viewer gets it in its environment). At most ``max_viewers`` run at once, and ``max_per_user`` of one user. A
viewer stops itself when no browser has shown it for ``idle_s``, and dies with the server however it exits
(Linux's parent-death signal, and the server's pipe to its stdin closing); `ReplayManager.close_all` stops
the rest at shutdown.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import secrets
import signal
import sys
from collections import deque
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy.orm import Session

from backend.services.jobs import get_job
from core.job_files import MODEL, TRAJECTORIES, JobFiles
from core.models import JobKind, JobStatus
from core.settings import Settings
from frontend.viewer import READY_PREFIX, TOKEN_ENV, VIEWER_MODULE

logger = logging.getLogger(__name__)

#: Lines of a viewer's output kept to explain a failed start.
_OUTPUT_TAIL_LINES = 20
_STOP_TIMEOUT_S = 5.0
#: Bytes of one line of viewer output; longer ones are cut rather than fatal.
_LINE_LIMIT_BYTES = 1024 * 1024


class ReplayNotAvailable(ValueError):
    """The job is not a succeeded evaluation with stored trajectories; the message says why."""


class ReplayUnavailable(RuntimeError):
    """No viewer could be started (too many run, or it failed); the message says why in one line."""


class TooManyReplays(ReplayUnavailable):
    """The user has as many viewers running as one user may; the message names the limit."""


def replay_results(session: Session, artifacts_dir: Path, owner_id: int, job_id: str) -> Path:
    """The results folder of the owner's succeeded evaluation ``job_id``, holding what a replay needs.

    Raises `backend.services.jobs.JobNotFound` for another user's or an unknown job, `ReplayNotAvailable`
    for one that cannot be replayed.
    """
    job = get_job(session, owner_id, job_id)
    if job.kind != JobKind.EVALUATE:
        raise ReplayNotAvailable(f"job {job_id} is a training job; replays show evaluations, so evaluate it first")
    if job.status != JobStatus.SUCCEEDED:
        raise ReplayNotAvailable(f"job {job_id} is {job.status}; its replay exists once the evaluation has succeeded")
    files = JobFiles.of(artifacts_dir, job.id)
    missing = [name for name in (TRAJECTORIES, MODEL) if not files.result(name).is_file()]
    if missing:
        raise ReplayNotAvailable(f"job {job_id} stored no {' or '.join(missing)}, so it cannot be replayed")
    return files.results_dir


@dataclass
class Viewer:
    """One running viewer process."""

    job_id: str
    owner_id: int
    token: str
    port: int
    process: asyncio.subprocess.Process

    @property
    def running(self) -> bool:
        return self.process.returncode is None


class ReplayManager:
    """The viewers of one server process, by job and by token; use it from the server's event loop only."""

    def __init__(self, *, idle_s: float, start_timeout_s: float, max_viewers: int, max_per_user: int):
        self.idle_s = idle_s
        self.start_timeout_s = start_timeout_s
        self.max_viewers = max_viewers
        self.max_per_user = max_per_user
        self._by_job: dict[str, Viewer] = {}
        self._by_token: dict[str, Viewer] = {}
        self._starting: dict[str, asyncio.Task[Viewer]] = {}
        self._starting_owner: dict[str, int] = {}
        self._watchers: set[asyncio.Task[None]] = set()

    @classmethod
    def from_settings(cls, settings: Settings) -> ReplayManager:
        return cls(
            idle_s=settings.replay_idle_s,
            start_timeout_s=settings.replay_start_timeout_s,
            max_viewers=settings.replay_max_viewers,
            max_per_user=settings.replay_max_viewers_per_user,
        )

    def find(self, token: str) -> Viewer | None:
        """The running viewer that ``token`` opens, or None (unknown, or its viewer has stopped)."""
        viewer = self._by_token.get(token)
        return viewer if viewer is not None and viewer.running else None

    async def open(self, job_id: str, owner_id: int, results_dir: Path) -> Viewer:
        """The viewer of ``owner_id``'s job ``job_id``: the running one, or a new one once it is ready.

        Raises `TooManyReplays` when the owner has ``max_per_user`` viewers running, `ReplayUnavailable` when
        ``max_viewers`` run already or the viewer fails to start.
        """
        viewer = self._by_job.get(job_id)
        if viewer is not None and viewer.running:
            return viewer
        starting = self._starting.get(job_id)
        if starting is None:
            self._check_limits(owner_id)
            starting = asyncio.ensure_future(self._start(job_id, owner_id, results_dir))
            self._starting[job_id] = starting
            self._starting_owner[job_id] = owner_id

            def started(_task: asyncio.Task[Viewer]) -> None:
                self._starting.pop(job_id, None)
                self._starting_owner.pop(job_id, None)

            starting.add_done_callback(started)
        # Shielded: a client that gives up waiting does not kill a start that others may wait for.
        return await asyncio.shield(starting)

    def _check_limits(self, owner_id: int) -> None:
        running = [viewer.owner_id for viewer in self._by_job.values() if viewer.running]
        owners = running + list(self._starting_owner.values())
        if len(owners) >= self.max_viewers:
            raise ReplayUnavailable(
                f"{len(owners)} replays are open, the most this server runs at once; try again later"
            )
        if owners.count(owner_id) >= self.max_per_user:
            raise TooManyReplays(
                f"you have {self.max_per_user} replays open, the most one user may (REPLAY_MAX_VIEWERS_PER_USER); "
                f"one stops {self.idle_s:g} s after no browser shows it"
            )

    async def _start(self, job_id: str, owner_id: int, results_dir: Path) -> Viewer:
        token = secrets.token_urlsafe(32)
        command = [sys.executable, "-m", VIEWER_MODULE, "--results", str(results_dir), "--port", "0"]
        command += ["--idle-s", f"{self.idle_s:g}", "--exit-with-stdin", "--parent-pid", str(os.getpid())]
        # Its own session, so that a stop reaches the whole process group; stdin stays open for as long as we live.
        # The token goes in the environment: any user of the machine can read a command line.
        process = await asyncio.create_subprocess_exec(
            *command,
            stdin=asyncio.subprocess.PIPE,
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.STDOUT,
            start_new_session=True,
            limit=_LINE_LIMIT_BYTES,
            env={**os.environ, TOKEN_ENV: token},
        )
        output: deque[str] = deque(maxlen=_OUTPUT_TAIL_LINES)
        try:
            port = await asyncio.wait_for(self._ready_port(process, output), self.start_timeout_s)
        except TimeoutError:
            await _stop(process)
            raise ReplayUnavailable(f"the replay viewer did not start within {self.start_timeout_s:g} s") from None
        except BaseException:
            await _stop(process)
            raise
        if port is None:
            code = await process.wait()
            logger.error("replay viewer for job %s exited with %s:\n%s", job_id, code, "\n".join(output))
            reason = next((line for line in reversed(output) if line.startswith("replay: error: ")), "")
            raise ReplayUnavailable(
                f"the replay viewer stopped while starting (exit status {code})"
                + (f": {reason.removeprefix('replay: error: ')}" if reason else "")
            )
        viewer = Viewer(job_id=job_id, owner_id=owner_id, token=token, port=port, process=process)
        self._by_job[job_id] = viewer
        self._by_token[viewer.token] = viewer
        watcher = asyncio.ensure_future(self._watch(viewer))
        self._watchers.add(watcher)
        watcher.add_done_callback(self._watchers.discard)
        logger.info("replay viewer for job %s runs on port %s (pid %s)", job_id, port, process.pid)
        return viewer

    @staticmethod
    async def _ready_port(process: asyncio.subprocess.Process, output: deque[str]) -> int | None:
        """The port the viewer announces, or None when its output ends first."""
        assert process.stdout is not None
        while (line := await _read_line(process.stdout)) is not None:
            output.append(line)
            if line.startswith(READY_PREFIX):
                return int(line.removeprefix(READY_PREFIX))
        return None

    async def _watch(self, viewer: Viewer) -> None:
        """Log the viewer's output until it exits, then forget it."""
        assert viewer.process.stdout is not None
        while (line := await _read_line(viewer.process.stdout)) is not None:
            logger.debug("replay viewer %s: %s", viewer.job_id, line)
        code = await viewer.process.wait()
        logger.info("replay viewer for job %s stopped (exit status %s)", viewer.job_id, code)
        if self._by_job.get(viewer.job_id) is viewer:
            del self._by_job[viewer.job_id]
        self._by_token.pop(viewer.token, None)

    async def close_all(self) -> None:
        """Stop every viewer, starting ones included."""
        for starting in list(self._starting.values()):
            starting.cancel()
        await asyncio.gather(*self._starting.values(), return_exceptions=True)
        await asyncio.gather(*(_stop(viewer.process) for viewer in self._by_job.values()))
        await asyncio.gather(*self._watchers, return_exceptions=True)
        self._by_job.clear()
        self._by_token.clear()


async def _read_line(stream: asyncio.StreamReader) -> str | None:
    """The next line of ``stream`` without its newline; None at the end."""
    try:
        raw = await stream.readline()
    except ValueError:  # a line over the limit: take what is buffered instead
        raw = await stream.read(_LINE_LIMIT_BYTES)
    return raw.decode(errors="replace").rstrip("\n") if raw else None


async def _stop(process: asyncio.subprocess.Process) -> None:
    """SIGTERM to the viewer's process group, SIGKILL if it is still there after a few seconds."""
    if process.returncode is not None:
        return
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGTERM)
    try:
        await asyncio.wait_for(process.wait(), _STOP_TIMEOUT_S)
    except TimeoutError:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        await process.wait()
