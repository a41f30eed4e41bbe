"""``/api/v1/devices``: upload, list, read and delete the current user's device models."""

from __future__ import annotations

from typing import Annotated, Any
from uuid import UUID

from fastapi import APIRouter, File, Form, HTTPException, UploadFile, status
from fastapi.responses import FileResponse

from backend.api.deps import CurrentUser, SessionDep, SettingsDep, StoreDep
from backend.schemas import DeviceOut, ErrorOut
from backend.services import devices, quotas
from backend.services.devices import (
    DeviceCheckFailed,
    DeviceNotFound,
    DeviceRejected,
    DeviceTooLarge,
    PreviewNotFound,
)

router = APIRouter(prefix="/devices", tags=["devices"])

_NOT_FOUND: dict[int | str, dict[str, Any]] = {
    404: {"model": ErrorOut, "description": "No such device in your account."}
}


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    # One file and the optional name; the parser refuses anything more.
    form_limits={"max_files": 1, "max_fields": 1},
    responses={
        413: {"model": ErrorOut, "description": "The upload is over the size limit."},
        429: {"model": ErrorOut, "description": "Your storage quota is reached; nothing was stored."},
        422: {"description": "The device does not validate (the detail says why, in one line), or the form is bad."},
        503: {"model": ErrorOut, "description": "The device could not be checked; nothing was stored."},
    },
)
def upload_device(
    file: Annotated[UploadFile, File(description="An MJCF .xml file, or a .zip of the model folder.")],
    session: SessionDep,
    store: StoreDep,
    settings: SettingsDep,
    user: CurrentUser,
    name: Annotated[str | None, Form(min_length=1, max_length=200, description="Defaults to the file's name.")] = None,
) -> DeviceOut:
    """Validate a device model with the simulator, store it and return its summary."""
    # One byte past the limit is enough to know the upload is too large.
    payload = file.file.read(settings.max_upload_bytes + 1)
    try:
        quotas.check_storage(session, settings.artifacts_dir, user.id, quotas.Quotas.from_settings(settings))
        device = devices.upload_device(
            session,
            store,
            owner_id=user.id,
            filename=file.filename,
            payload=payload,
            name=name,
            max_upload_bytes=settings.max_upload_bytes,
            check_timeout_s=settings.device_validation_timeout_s,
        )
    except DeviceTooLarge as error:
        raise HTTPException(status.HTTP_413_CONTENT_TOO_LARGE, str(error)) from error
    except quotas.QuotaExceeded as error:
        raise HTTPException(status.HTTP_429_TOO_MANY_REQUESTS, str(error)) from error
    except DeviceRejected as error:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, str(error)) from error
    except DeviceCheckFailed as error:
        raise HTTPException(
            status.HTTP_503_SERVICE_UNAVAILABLE, f"{error}; nothing was stored, try again later"
        ) from error
    return DeviceOut.model_validate(device)


@router.get("")
def list_devices(session: SessionDep, user: CurrentUser) -> list[DeviceOut]:
    """The current user's devices, newest first."""
    return [DeviceOut.model_validate(device) for device in devices.list_devices(session, user.id)]


@router.get("/{device_id}", responses=_NOT_FOUND)
def get_device(device_id: UUID, session: SessionDep, user: CurrentUser) -> DeviceOut:
    """One of the current user's devices."""
    try:
        return DeviceOut.model_validate(devices.get_device(session, user.id, str(device_id)))
    except DeviceNotFound as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error)) from error


@router.get(
    "/{device_id}/preview.png",
    responses={
        404: {"model": ErrorOut, "description": "No such device in your account, or it has no preview."},
        200: {"content": {"image/png": {}}, "description": "The device drawn at its initial pose."},
    },
    response_class=FileResponse,
)
def get_preview(device_id: UUID, session: SessionDep, store: StoreDep, user: CurrentUser) -> FileResponse:
    """A picture of one of the current user's devices, framed to its bounding box."""
    try:
        path = devices.preview_file(session, store, user.id, str(device_id))
    except (DeviceNotFound, PreviewNotFound) as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error)) from error
    return FileResponse(path, media_type="image/png")


@router.delete("/{device_id}", status_code=status.HTTP_204_NO_CONTENT, responses=_NOT_FOUND)
def delete_device(device_id: UUID, session: SessionDep, store: StoreDep, user: CurrentUser) -> None:
    """Delete one of the current user's devices and its stored file."""
    try:
        devices.delete_device(session, store, user.id, str(device_id))
    except DeviceNotFound as error:
        raise HTTPException(status.HTTP_404_NOT_FOUND, str(error)) from error
