"""Paths inside an upload: zip entries and the file references of its MJCF files."""

from __future__ import annotations

import posixpath
import re
from collections import defaultdict

from sim.devices.limits import DeviceRejected

# "http:", "C:" and the like: MuJoCo may hand such names to a resource provider or the file system.
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


def safe_relative_path(raw: str, where: str) -> str:
    """``raw`` as a normalised relative POSIX path; rejects absolute paths, ``..``, URLs and control characters."""
    # Zips written on Windows may use backslashes as separators, so they get no chance to hide a "..".
    path = raw.replace("\\", "/")
    if any(ord(char) < 32 for char in path):
        raise DeviceRejected(f"{where} {raw!r} contains control characters; rename it")
    if path.startswith("/") or _SCHEME.match(path):
        raise DeviceRejected(f"{where} {raw!r} is an absolute path or URL; use a path relative to the model")
    parts = [part for part in path.split("/") if part not in ("", ".")]
    if ".." in parts:
        raise DeviceRejected(f"{where} {raw!r} goes up with '..'; keep every file inside the upload")
    return "/".join(parts)


def file_suffix(path: str) -> str:
    return posixpath.splitext(path)[1].lower()


def check_unique_base_names(paths: list[str]) -> None:
    by_base_name: defaultdict[str, list[str]] = defaultdict(list)
    for path in paths:
        by_base_name[posixpath.basename(path)].append(path)
    collisions = [sorted(group) for group in by_base_name.values() if len(group) > 1]
    if collisions:
        listed = "; ".join(" and ".join(repr(path) for path in group) for group in collisions)
        raise DeviceRejected(
            f"files share a name in different folders ({listed}); MuJoCo finds assets by file name alone, rename them"
        )
