"""Device uploads: checked by ``python -m sim.devices`` in a child process, stored, and kept per owner."""

from __future__ import annotations

import logging
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path, PurePosixPath

from pydantic import ValidationError
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.schemas import DeviceSummary
from backend.services.children import ChildTimedOut, python_module, run_child
from core.models import Device
from core.storage import PREVIEW_SUFFIX, ArtifactKind, ArtifactStore

logger = logging.getLogger(__name__)

#: How the checker reports a rejection on stderr (exit status 1); any other failure is the checker's own.
CHECKER_ERROR_PREFIX = "simuser: error: "
#: Longest file name kept from a client, in UTF-8 bytes (filesystems allow 255); the suffix is kept whole.
_MAX_FILENAME_BYTES = 200
_MAX_SUFFIX_BYTES = 16
_BINARY_UNITS = (("MiB", 1024 * 1024), ("KiB", 1024))
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


class DeviceTooLarge(ValueError):
    """The upload is over the size limit."""


class DeviceRejected(ValueError):
    """The checker refused the upload; the message is its one-line reason."""


class DeviceCheckFailed(RuntimeError):
    """The checker itself failed (it crashed, timed out or answered nonsense), so the upload was not judged."""


class DeviceNotFound(LookupError):
    """No device with that id belongs to the user."""


class PreviewNotFound(LookupError):
    """The device has no preview image (no headless OpenGL when it was uploaded)."""


def upload_limit_message(limit_bytes: int) -> str:
    """The one line that tells a client its upload is over ``limit_bytes``."""
    size = f"{limit_bytes:,} bytes"
    for unit, unit_bytes in _BINARY_UNITS:
        if limit_bytes >= unit_bytes:
            size = f"{limit_bytes / unit_bytes:.4g} {unit} ({size})"
            break
    return f"the upload is larger than the limit of {size}; make the device smaller"


def display_filename(filename: str | None) -> str:
    """The base name of a client's file name, printable and short: for display, never a path in the artifact store."""
    base = PurePosixPath((filename or "").replace("\\", "/")).name
    base = "".join(char for char in base if char.isprintable())
    if base.strip(".") == "":
        return "upload"
    stem, suffix = os.path.splitext(base)
    if len(suffix.encode()) > _MAX_SUFFIX_BYTES:
        stem, suffix = base, ""
    stem = stem.encode()[: _MAX_FILENAME_BYTES - len(suffix.encode())].decode(errors="ignore")
    return stem + suffix


def check_device(filename: str, payload: bytes, *, timeout_s: float) -> tuple[DeviceSummary, bytes | None]:
    """Run ``python -m sim.devices --preview`` on the upload (MuJoCo stays out of this process).

    Returns its summary and the PNG preview it drew (None when it could not draw one). Raises `DeviceRejected`
    with the checker's message when it refuses the upload, `DeviceCheckFailed` when the checker does not give a
    verdict within ``timeout_s``.
    """
    with tempfile.TemporaryDirectory(prefix="simuser-upload-") as folder:
        # Under the client's name, so that the checker's messages name their file. ``-m`` puts this process's
        # working directory on the checker's sys.path, not this folder, so the name cannot shadow a module.
        # The upload gets a folder of its own, so that its name cannot be the preview's.
        path = Path(folder) / "upload" / filename
        path.parent.mkdir()
        preview_path = Path(folder) / "preview.png"
        path.write_bytes(payload)
        try:
            checker = run_child(
                python_module("sim.devices", str(path), "--preview", str(preview_path)), timeout_s=timeout_s
            )
        except ChildTimedOut:
            raise DeviceCheckFailed(f"the device check did not finish within {timeout_s:g} s") from None
        preview = preview_path.read_bytes() if preview_path.is_file() else None
    stdout, errors = checker.stdout, checker.stderr_lines()
    if checker.returncode == 1 and errors and errors[-1].startswith(CHECKER_ERROR_PREFIX):
        raise DeviceRejected(errors[-1].removeprefix(CHECKER_ERROR_PREFIX))
    if checker.returncode != 0:
        logger.error("device checker exited with %s: %s", checker.returncode, "\n".join(errors[-20:]))
        raise DeviceCheckFailed(f"the device checker failed (exit status {checker.returncode})")
    try:
        summary = DeviceSummary.model_validate_json(stdout)
    except ValidationError as error:
        logger.error("device checker printed an unexpected summary: %s", error)
        raise DeviceCheckFailed("the device checker printed an unexpected summary") from None
    if preview is not None and not preview.startswith(_PNG_SIGNATURE):
        logger.error("device checker wrote a preview that is not a PNG; dropping it")
        preview = None
    return summary, preview


def upload_device(
    session: Session,
    store: ArtifactStore,
    *,
    owner_id: int,
    filename: str | None,
    payload: bytes,
    name: str | None,
    max_upload_bytes: int,
    check_timeout_s: float,
) -> Device:
    """Check an upload, store its file and preview and record it for ``owner_id``; on any failure nothing stays."""
    if len(payload) > max_upload_bytes:
        raise DeviceTooLarge(upload_limit_message(max_upload_bytes))
    shown_filename = display_filename(filename)
    summary, preview = check_device(shown_filename, payload, timeout_s=check_timeout_s)
    storage_key = store.put(ArtifactKind.DEVICES, payload)
    try:
        if preview is not None:
            store.put_beside(storage_key, PREVIEW_SUFFIX, preview)
        device = Device(
            owner_id=owner_id,
            name=name or PurePosixPath(shown_filename).stem or shown_filename,
            filename=shown_filename,
            storage_key=storage_key,
            summary=summary.model_dump(mode="json"),
            size_bytes=len(payload),
        )
        session.add(device)
        session.commit()
    except BaseException:
        session.rollback()
        store.delete(storage_key, PREVIEW_SUFFIX)
        raise
    return device


def list_devices(session: Session, owner_id: int) -> Sequence[Device]:
    """The devices of ``owner_id``, newest first."""
    statement = select(Device).where(Device.owner_id == owner_id).order_by(Device.created_at.desc(), Device.id.desc())
    return session.scalars(statement).all()


def get_device(session: Session, owner_id: int, device_id: str) -> Device:
    """The device ``device_id`` if ``owner_id`` owns it; another user's device is reported as missing."""
    device = session.get(Device, device_id)
    if device is None or device.owner_id != owner_id:
        raise DeviceNotFound(f"no device {device_id} in your account")
    return device


def delete_device(session: Session, store: ArtifactStore, owner_id: int, device_id: str) -> None:
    """Delete the device row, commit, then its files (a crash in between leaves orphan files, never a dead row)."""
    device = get_device(session, owner_id, device_id)
    session.delete(device)
    session.commit()
    store.delete(device.storage_key, PREVIEW_SUFFIX)


def preview_file(session: Session, store: ArtifactStore, owner_id: int, device_id: str) -> Path:
    """The preview PNG of the owner's device ``device_id``."""
    path = store.beside(get_device(session, owner_id, device_id).storage_key, PREVIEW_SUFFIX)
    if not path.is_file():
        raise PreviewNotFound(f"device {device_id} has no preview image")
    return path
