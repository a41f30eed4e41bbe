"""Artifact storage: files under ``<data_dir>/artifacts/<kind>/<id>``, named by the server, written atomically."""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
import uuid
from enum import StrEnum
from pathlib import Path

#: A storage key as `ArtifactStore.put` makes it; anything else is refused before it reaches the filesystem.
_KEY_PATTERN = re.compile(r"(?P<kind>[a-z]+)/(?P<id>[0-9a-f]{32})")
#: What may follow a blob's name to name a file stored beside it (a device's preview image, say).
_SIDECAR_PATTERN = re.compile(r"(\.[a-z]+)+")
#: A device's preview image, stored beside its blob (the API writes it, an evaluation's report shows it).
PREVIEW_SUFFIX = ".preview.png"


class ArtifactKind(StrEnum):
    """The folders of the artifact store."""

    DEVICES = "devices"
    SHARED = "shared"
    """Files kept once by their content (SHA-256), linked into every job folder that holds them."""


class ArtifactStore:
    """Blobs on the local filesystem, addressed by keys the server makes up (never by a client's filename)."""

    def __init__(self, root: Path) -> None:
        self.root = root

    def put(self, kind: ArtifactKind, data: bytes) -> str:
        """Store ``data`` under a new key and return the key; a reader never sees a partly written file."""
        key = f"{kind.value}/{uuid.uuid4().hex}"
        _write_atomic(self.path(key), data)
        return key

    def put_beside(self, key: str, suffix: str, data: bytes) -> None:
        """Store ``data`` beside the blob of ``key``, as ``<blob><suffix>``, atomically."""
        _write_atomic(self.beside(key, suffix), data)

    def beside(self, key: str, suffix: str) -> Path:
        """The file ``<blob><suffix>`` beside the blob of ``key`` (it may not exist)."""
        if _SIDECAR_PATTERN.fullmatch(suffix) is None:
            raise ValueError(f"not a sidecar suffix: {suffix!r}")
        path = self.path(key)
        return path.with_name(path.name + suffix)

    def delete(self, key: str, *sidecar_suffixes: str) -> None:
        """Remove the blob under ``key`` and the files beside it with ``sidecar_suffixes``; missing ones are fine."""
        for suffix in sidecar_suffixes:
            self.beside(key, suffix).unlink(missing_ok=True)
        self.path(key).unlink(missing_ok=True)

    def share(self, path: Path) -> Path:
        """Keep ``path`` once by its content: the first file with these bytes moves into the shared folder, and
        ``path`` becomes a hard link to it, as does every later file with the same bytes (an evaluation's
        compiled scene, the same for every evaluation of one user on one device). Where the filesystem has no
        hard links the file stays as it is. Returns the shared file (or ``path``)."""
        digest = hashlib.sha256()
        with path.open("rb") as file:
            for chunk in iter(lambda: file.read(1 << 20), b""):
                digest.update(chunk)
        shared = self.root / ArtifactKind.SHARED.value / digest.hexdigest()
        shared.parent.mkdir(parents=True, exist_ok=True)
        try:
            if not shared.exists():
                os.link(path, shared)
                return shared
            if shared.samefile(path):
                return shared
            # Through a temporary link beside it, so that ``path`` is never missing for a reader.
            temporary = path.with_name(f".sharing-{uuid.uuid4().hex}")
            os.link(shared, temporary)
            os.replace(temporary, path)
        except OSError:
            return path
        return shared

    def path(self, key: str) -> Path:
        """The file of ``key``; raises `ValueError` for anything `put` could not have made."""
        match = _KEY_PATTERN.fullmatch(key)
        if match is None or match["kind"] not in {kind.value for kind in ArtifactKind}:
            raise ValueError(f"not an artifact key: {key!r}")
        return self.root / match["kind"] / match["id"]


def _write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in its folder, so no reader sees it half written."""
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor, temporary = tempfile.mkstemp(dir=path.parent, prefix=".incoming-")
    try:
        with os.fdopen(descriptor, "wb") as file:
            file.write(data)
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
