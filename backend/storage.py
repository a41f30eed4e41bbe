"""Artifact storage: files under ``<data_dir>/artifacts/<kind>/<id>``, named by the server, written atomically."""

from __future__ import annotations

import os
import re
import tempfile
import uuid
from enum import StrEnum
from pathlib import Path

#: A storage key as `ArtifactStore.put` makes it; anything else is refused before it reaches the filesystem.
_KEY_PATTERN = re.compile(r"(?P<kind>[a-z]+)/(?P<id>[0-9a-f]{32})")


class ArtifactKind(StrEnum):
    """The folders of the artifact store."""

    DEVICES = "devices"


class ArtifactStore:
    """Blobs on the local filesystem, addressed by keys the server makes up (never by a client's filename)."""

    def __init__(self, root: Path) -> None:
        self.root = root

    def put(self, kind: ArtifactKind, data: bytes) -> str:
        """Store ``data`` under a new key and return the key; a reader never sees a partly written file."""
        key = f"{kind.value}/{uuid.uuid4().hex}"
        path = self.path(key)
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
        return key

    def delete(self, key: str) -> None:
        """Remove the blob under ``key``; a key with no blob is not an error."""
        self.path(key).unlink(missing_ok=True)

    def path(self, key: str) -> Path:
        """The file of ``key``; raises `ValueError` for anything `put` could not have made."""
        match = _KEY_PATTERN.fullmatch(key)
        if match is None or match["kind"] not in {kind.value for kind in ArtifactKind}:
            raise ValueError(f"not an artifact key: {key!r}")
        return self.root / match["kind"] / match["id"]
