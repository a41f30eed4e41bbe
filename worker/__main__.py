"""``python -m worker``: one worker process, running one job at a time from the queues in ``WORKER_QUEUES``.

Settings come from the same environment as the server's (``SIMUSER_DATA_DIR``, ``DATABASE_URL``,
``REDIS_URL``, ...); the server migrates the database, so start it (or ``python -m backend db upgrade``) first.
"""

from __future__ import annotations

import sys

from core.settings import SettingsError, load_settings
from worker.app import create_celery
from worker.recovery import LostJobSweeper


def main() -> int:
    try:
        settings = load_settings()
    except SettingsError as error:
        print(f"simuser: error: {error}", file=sys.stderr)
        return 1
    app = create_celery(settings)
    app.steps["worker"].add(LostJobSweeper)
    arguments = ["worker", "--concurrency=1", "--pool=prefork", f"--queues={settings.worker_queues}", "--loglevel=INFO"]
    if settings.redis_url is None:
        # Worker-to-worker messages need broadcast, which the embedded broker lacks.
        arguments += ["--without-gossip", "--without-mingle", "--without-heartbeat"]
    app.worker_main(arguments)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
