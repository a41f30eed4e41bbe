"""``python -m sim.studies.power``: how many episodes a study needs, from a pilot evaluation's results (JSON on
stdin: ``results_dir``, ``difference_s``, ``alpha``, ``power``), printed as JSON; a bad request prints one
``simuser: error:`` line and exits with status 1. The API runs it so that it never imports the statistics."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from sim.check_config import ERROR_PREFIX
from sim.studies.statistics import load_condition, required_episodes


def main() -> int:
    try:
        request = json.load(sys.stdin)
        pilot = load_condition("pilot", Path(request["results_dir"]))
        estimate = required_episodes(
            pilot, float(request["difference_s"]), alpha=float(request["alpha"]), power=float(request["power"])
        )
    except (json.JSONDecodeError, KeyError, ValueError, OSError) as error:
        print(f"{ERROR_PREFIX}{error}", file=sys.stderr)
        return 1
    json.dump(estimate, sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
