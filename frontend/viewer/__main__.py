"""``python -m frontend.viewer --results DIR``: replay an evaluation's results folder in a browser.

Listens on 127.0.0.1 only (the backend proxies it) and never asks for a share URL. With a token in
``$SIMUSER_REPLAY_TOKEN`` (`frontend.viewer.TOKEN_ENV`), as the backend starts it, it answers only requests
that carry the token in `frontend.viewer.TOKEN_HEADER`. Prints `frontend.viewer.READY_PREFIX` and the port
once the scene is built; exits when no browser has been connected for ``--idle-s`` seconds, on SIGTERM, with
``--exit-with-stdin`` when stdin closes, and with ``--parent-pid`` when that process dies, even by SIGKILL.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import logging
import os
import signal
import sys
import threading
from collections.abc import Sequence
from pathlib import Path
from types import FrameType

from frontend.viewer import READY_PREFIX, TOKEN_ENV

LOOPBACK = "127.0.0.1"
_PR_SET_PDEATHSIG = 1
#: The exit status when the parent was gone before the viewer could tie itself to it.
EXIT_ORPHANED = 3


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m frontend.viewer", description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, required=True, help="an evaluation's results folder")
    parser.add_argument("--port", type=int, default=0, help="TCP port on 127.0.0.1; 0 (default): any free one")
    parser.add_argument(
        "--idle-s", type=float, default=300.0, help="exit after this many seconds without a browser (default 300)"
    )
    parser.add_argument("--no-eye", action="store_true", help="do not render the egocentric camera")
    parser.add_argument(
        "--exit-with-stdin", action="store_true", help="exit when stdin closes (the backend holds it open)"
    )
    parser.add_argument("--parent-pid", type=int, help="die with this process, the one that starts the viewer")
    return parser


def _die_with_parent(parent_pid: int) -> bool:
    """Have Linux SIGKILL this process when its parent dies, however it dies; False when it is gone already."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    return os.getppid() == parent_pid


def _exit_when_stdin_closes(stop: threading.Event) -> None:
    def wait() -> None:
        while sys.stdin.buffer.read(4096):
            pass
        stop.set()

    threading.Thread(target=wait, name="stdin-watch", daemon=True).start()


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.parent_pid is not None and not _die_with_parent(args.parent_pid):
        return EXIT_ORPHANED
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    stop = threading.Event()

    def on_term(_signal: int, _frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, on_term)
    if args.exit_with_stdin:
        _exit_when_stdin_closes(stop)

    # Imported after the arguments are checked: they take a second to load.
    import viser

    from frontend.viewer.app import ReplayData, ReplayViewer
    from frontend.viewer.gate import requiring_token
    from frontend.viewer.replay import ReplayDataError

    try:
        data = ReplayData.load(args.results)
    except ReplayDataError as error:
        print(f"replay: error: {error}", file=sys.stderr)
        return 1
    token = os.environ.pop(TOKEN_ENV, None)
    with requiring_token(token) if token else contextlib.nullcontext():
        server = viser.ViserServer(host=LOOPBACK, port=args.port, verbose=False)
    try:
        viewer = ReplayViewer(server, data)
        print(f"{READY_PREFIX}{server.get_port()}", flush=True)
        if not args.no_eye:
            viewer.add_eye_view()
        viewer.run(idle_s=args.idle_s, stop=stop)
    finally:
        server.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
