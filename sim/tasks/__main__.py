"""``python -m sim.tasks``: every task's description as JSON on stdout (what ``GET /api/v1/tasks`` serves).

The API runs this in a child process, so that it learns the tasks' parameters without importing MuJoCo.
"""

from __future__ import annotations

import json
import sys

from sim.tasks import describe_tasks


def main() -> int:
    json.dump({"tasks": describe_tasks()}, sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
