"""``python -m worker``: one worker process, running one job at a time from the queues in ``WORKER_QUEUES``.

Settings come from the same environment as the server's (``SIMUSER_DATA_DIR``, ``DATABASE_URL``,
``REDIS_URL``, ...); the server migrates the database, so start it (or ``python -m backend db upgrade``) first.
SIGTERM stops it warm: the running job stops (a training writes its checkpoint) and goes back to the queue.
``python -m worker.supervise`` runs it and starts it again when it dies.
"""

from __future__ import annotations

import sys

from core.settings import SettingsError, load_settings
from worker.app import create_celery
from worker.lifecycle import LivenessBeat, install_graceful_stop
from worker.recovery import LostJobSweeper
from worker.supervise import EXIT_BAD_SETTINGS


def main(argv: list[str] | None = None) -> int:
    """``--hostname NAME@%h`` names the worker (Celery's node name; default ``celery@<host>``): each of several
    workers on one machine needs its own."""
    extra = list(sys.argv[1:] if argv is None else argv)
    if extra and (len(extra) != 2 or extra[0] != "--hostname"):
        print("simuser: error: python -m worker takes only --hostname NAME@%h", file=sys.stderr)
        return EXIT_BAD_SETTINGS
    try:
        settings = load_settings()
    except SettingsError as error:
        print(f"simuser: error: {error}", file=sys.stderr)
        return EXIT_BAD_SETTINGS
    app = create_celery(settings)
    app.steps["worker"].add(LostJobSweeper)
    app.steps["worker"].add(LivenessBeat)
    install_graceful_stop()
    arguments = ["worker", "--concurrency=1", "--pool=prefork", f"--queues={settings.worker_queues}", "--loglevel=INFO"]
    arguments += [f"--hostname={extra[1]}"] if extra else []
    if settings.redis_url is None:
        # Worker-to-worker messages need broadcast, which the embedded broker lacks.
        arguments += ["--without-gossip", "--without-mingle", "--without-heartbeat"]
    app.worker_main(arguments)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
