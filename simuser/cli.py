"""One command for both halves of the project, each loaded only when its commands run.

``sim`` (the simulated user) knows nothing of the web; ``backend`` (the platform) never imports
MuJoCo at import time. This module only dispatches on the first word.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

#: Commands that the platform (``backend.cli``) implements, with their help lines.
PLATFORM_COMMANDS = {
    "serve": "run the REST API on 127.0.0.1:$PORT (migrates the database first)",
    "users": "manage users: `simuser users create NAME` prints the new API token on its last line",
    "db": "manage the database: `simuser db upgrade` migrates it to the newest schema",
}


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if args and args[0] in PLATFORM_COMMANDS:
        from backend.cli import main as platform_main

        return platform_main(args)
    from sim.cli import main as sim_main

    return sim_main(args, extra_commands=PLATFORM_COMMANDS)
