"""Worker liveness: each worker rewrites ``<artifacts>/workers/<node name>.json`` every beat; ``/healthz``
reads the files' ages.

A file in the artifact folder needs no table and works with every broker (the embedded one has no place for
arbitrary keys), and every worker shares that folder already: a worker that cannot write there cannot run
jobs either. The file holds the node name and the pid of the worker's main process; its modification time is
the beat. A graceful stop removes it; a killed worker's file just ages. No Celery here: the API imports it.
"""

from __future__ import annotations

import json
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path

LIVENESS_FOLDER = "workers"
#: A worker beats at least this often, and more often when `beat_interval_s` asks for it.
MAX_BEAT_INTERVAL_S = 10.0
#: How many beats fit into ``down_after_s``: one missed beat, or a slow disk, must not read as a dead worker.
BEATS_PER_THRESHOLD = 3
_UNSAFE_NAME_CHARACTERS = re.compile(r"[^A-Za-z0-9@._-]")


@dataclass(frozen=True)
class WorkerBeat:
    """One worker's last sign of life."""

    node: str
    pid: int
    age_s: float


def liveness_dir(artifacts_dir: Path) -> Path:
    """The folder of the workers' liveness files."""
    return artifacts_dir / LIVENESS_FOLDER


def beat_interval_s(down_after_s: float) -> float:
    """How often a worker beats so that ``/healthz`` with ``down_after_s`` never takes it for dead."""
    return min(MAX_BEAT_INTERVAL_S, down_after_s / BEATS_PER_THRESHOLD)


def _path(folder: Path, node: str) -> Path:
    return folder / f"{_UNSAFE_NAME_CHARACTERS.sub('_', node)}.json"


def write_beat(folder: Path, node: str, pid: int) -> None:
    """Record that the worker ``node`` (main process ``pid``) is alive now; a reader never sees half a file."""
    folder.mkdir(parents=True, exist_ok=True)
    path = _path(folder, node)
    partial = path.with_name(f".{path.name}.{pid}.tmp")
    partial.write_text(json.dumps({"node": node, "pid": pid}))
    os.replace(partial, path)


def remove_beat(folder: Path, node: str, pid: int) -> None:
    """Forget ``node`` at its graceful stop, unless another process of the same name has beaten since."""
    path = _path(folder, node)
    beat = _read(path)
    if beat is not None and beat.pid == pid:
        path.unlink(missing_ok=True)


def _read(path: Path, now: float | None = None) -> WorkerBeat | None:
    try:
        age_s = (time.time() if now is None else now) - path.stat().st_mtime
        record = json.loads(path.read_text())
        return WorkerBeat(node=str(record["node"]), pid=int(record["pid"]), age_s=age_s)
    except (OSError, ValueError, KeyError, TypeError):
        return None  # gone meanwhile, or not a liveness file


def worker_beats(folder: Path) -> list[WorkerBeat]:
    """Every worker's last beat, the most recent first."""
    now = time.time()
    beats = [beat for path in folder.glob("*.json") if (beat := _read(path, now)) is not None]
    return sorted(beats, key=lambda beat: beat.age_s)


def alive_workers(folder: Path, down_after_s: float) -> list[WorkerBeat]:
    """The workers that beat within the last ``down_after_s`` seconds."""
    return [beat for beat in worker_beats(folder) if beat.age_s <= down_after_s]
