"""``python -m sim.devices FILE [--preview PNG]``: validate an upload, print its summary as JSON, and, if asked,
write a preview image drawn in the same child process as the compile.

A rejection is one line on stderr, ``simuser: error: <why>``, and exit status 1; the REST API parses both.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from sim.devices.limits import DeviceRejected
from sim.devices.preview import PREVIEW_SIZE_PX
from sim.devices.sandbox import run_compile_child, validate_with_preview


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim.devices", description="validate a device upload")
    parser.add_argument("file", nargs="?", help="an MJCF .xml file or a .zip of the model folder")
    parser.add_argument("--preview", type=Path, metavar="PNG", help="also write a preview image of the device here")
    # Internal: the child process of compile_in_child.
    parser.add_argument("--compile-child", type=int, metavar="MEMORY_BYTES", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.compile_child is not None:
        run_compile_child(args.compile_child)
        return 0
    if args.file is None:
        parser.error("the following arguments are required: file")
    path = Path(args.file)
    try:
        summary, preview = validate_with_preview(
            path.name, path.read_bytes(), preview_size_px=PREVIEW_SIZE_PX if args.preview else None
        )
        if args.preview is not None and preview is not None:
            args.preview.write_bytes(preview)
    except OSError as error:
        print(f"simuser: error: cannot read {args.file!r}: {error.strerror}", file=sys.stderr)
        return 1
    except DeviceRejected as error:
        print(f"simuser: error: {error}", file=sys.stderr)
        return 1
    print(json.dumps(summary.to_dict(), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
