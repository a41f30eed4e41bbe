"""``python -m sim.check_config``: check a training config (JSON on stdin) with `sim.config`, in its own process.

The API runs this so that it can refuse a bad config at once without importing MuJoCo. On success it prints
the resolved config (every default filled in) as JSON; on a bad config it prints ``simuser: error: <why>`` on
stderr and exits with status 1. A distillation's student comes with its teacher's config, as
``{"config": {...}, "teacher": {"name": "shipped:pointing", "config": {...}}}``, and is checked against it too
(`sim.teaching.check_student`).
"""

from __future__ import annotations

import json
import sys

from sim.config import ConfigError, RunConfig, from_mapping, to_mapping
from sim.teaching import check_student

ERROR_PREFIX = "simuser: error: "


def main() -> int:
    try:
        mapping = json.load(sys.stdin)
    except json.JSONDecodeError as error:
        print(f"{ERROR_PREFIX}the config is not valid JSON: {error}", file=sys.stderr)
        return 1
    if not isinstance(mapping, dict):
        print(f"{ERROR_PREFIX}the config must be a JSON object", file=sys.stderr)
        return 1
    teacher = mapping.get("teacher") if set(mapping) == {"config", "teacher"} else None
    try:
        if isinstance(teacher, dict):
            config = from_mapping(RunConfig, mapping["config"])
            check_student(config, from_mapping(RunConfig, teacher["config"]), str(teacher["name"]))
        else:
            config = from_mapping(RunConfig, mapping)
    except ConfigError as error:
        print(f"{ERROR_PREFIX}{error}", file=sys.stderr)
        return 1
    json.dump(to_mapping(config), sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
