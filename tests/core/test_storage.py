"""The artifact store: server-made keys, atomic writes, no way out of its root."""

from __future__ import annotations

from pathlib import Path

import pytest

from core.storage import ArtifactKind, ArtifactStore


def test_put_writes_the_bytes_under_a_new_key_and_delete_removes_them(tmp_path: Path) -> None:
    store = ArtifactStore(tmp_path)
    first, second = store.put(ArtifactKind.DEVICES, b"one"), store.put(ArtifactKind.DEVICES, b"two")
    assert first != second and first.startswith("devices/")
    assert store.path(first) == tmp_path / first
    assert store.path(first).read_bytes() == b"one"
    # Nothing left behind by the temporary-file-and-rename write.
    assert sorted(path.name for path in (tmp_path / "devices").iterdir()) == sorted(
        key.split("/")[1] for key in (first, second)
    )
    store.delete(first)
    store.delete(first)
    assert not store.path(first).exists()
    assert store.path(second).read_bytes() == b"two"


@pytest.mark.parametrize(
    "key", ["devices/../../etc/passwd", "/etc/passwd", "devices/ABC", "jobs/" + "0" * 32, "devices/" + "0" * 32 + "/x"]
)
def test_keys_that_put_could_not_have_made_are_refused(tmp_path: Path, key: str) -> None:
    with pytest.raises(ValueError, match="not an artifact key"):
        ArtifactStore(tmp_path).path(key)


def test_files_with_the_same_bytes_are_kept_once(tmp_path: Path) -> None:
    store = ArtifactStore(tmp_path / "artifacts")
    first, second, other = (tmp_path / "jobs" / name / "model.mjb" for name in ("a", "b", "c"))
    for path, data in ((first, b"scene" * 1000), (second, b"scene" * 1000), (other, b"another scene")):
        path.parent.mkdir(parents=True)
        path.write_bytes(data)
    shared = store.share(first)
    assert store.share(second) == shared and store.share(first) == shared
    assert store.share(other) != shared
    assert first.samefile(second) and first.samefile(shared) and not other.samefile(shared)
    assert first.read_bytes() == second.read_bytes() == b"scene" * 1000 and other.read_bytes() == b"another scene"
    assert shared.stat().st_nlink == 3
    assert sorted(path.name for path in second.parent.iterdir()) == ["model.mjb"]  # no temporary link left
