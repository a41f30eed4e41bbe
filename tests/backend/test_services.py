"""The service layer and the migrations on a real database (SQLite and PostgreSQL), without the HTTP server."""

from __future__ import annotations

import pytest
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from backend.services.devices import (
    CHECKER_ERROR_PREFIX,
    DeviceCheckFailed,
    DeviceRejected,
    DeviceTooLarge,
    check_device,
    display_filename,
    upload_device,
)
from backend.services.users import create_user
from core.settings import Settings
from core.storage import ArtifactStore
from sim.check_config import ERROR_PREFIX
from tests.backend.conftest import BUTTON_XML, UNCOMPILABLE_XML

CHECK_TIMEOUT_S = 120.0


def test_the_services_read_rejections_with_the_prefix_the_checkers_print() -> None:
    # The checkers run in `sim`, which the backend does not import: the prefix is written on both sides.
    assert CHECKER_ERROR_PREFIX == ERROR_PREFIX


def test_upload_whose_commit_fails_leaves_no_file(settings: Settings, session: Session) -> None:
    store = ArtifactStore(settings.artifacts_dir)
    # No such user: the foreign key fails at commit, after the file was written.
    with pytest.raises(IntegrityError):
        upload_device(
            session,
            store,
            owner_id=987654,
            filename="button.xml",
            payload=BUTTON_XML,
            name=None,
            max_upload_bytes=settings.max_upload_bytes,
            check_timeout_s=CHECK_TIMEOUT_S,
        )
    assert [path for path in settings.artifacts_dir.rglob("*") if path.is_file()] == []


def test_upload_stores_the_file_and_the_summary(settings: Settings, session: Session) -> None:
    store = ArtifactStore(settings.artifacts_dir)
    owner = create_user(session, "frank").user
    device = upload_device(
        session,
        store,
        owner_id=owner.id,
        filename="C:\\designs\\button.xml",
        payload=BUTTON_XML,
        name=None,
        max_upload_bytes=settings.max_upload_bytes,
        check_timeout_s=CHECK_TIMEOUT_S,
    )
    assert (device.name, device.filename, device.summary["sites"]) == ("button", "button.xml", ["target", "rim"])
    assert store.path(device.storage_key).read_bytes() == BUTTON_XML


def test_upload_over_the_limit_is_refused_before_the_check(settings: Settings, session: Session) -> None:
    store = ArtifactStore(settings.artifacts_dir)
    with pytest.raises(DeviceTooLarge, match=r"limit of 100 bytes;"):
        upload_device(
            session,
            store,
            owner_id=1,
            filename="button.xml",
            payload=BUTTON_XML,
            name=None,
            max_upload_bytes=100,
            check_timeout_s=CHECK_TIMEOUT_S,
        )


def test_check_device_passes_the_checkers_message() -> None:
    with pytest.raises(DeviceRejected, match=r"^the model does not compile: .*size"):
        check_device("broken.xml", UNCOMPILABLE_XML, timeout_s=CHECK_TIMEOUT_S)


def test_check_device_that_runs_too_long_fails_without_a_verdict() -> None:
    with pytest.raises(DeviceCheckFailed, match=r"did not finish within 0.01 s"):
        check_device("button.xml", BUTTON_XML, timeout_s=0.01)


@pytest.mark.parametrize(
    ("client_name", "shown"),
    [
        ("button.xml", "button.xml"),
        ("../../etc/passwd", "passwd"),
        ("C:\\Users\\me\\panel.zip", "panel.zip"),
        ("..", "upload"),
        ("", "upload"),
        (None, "upload"),
        ("tab\there.xml", "tabhere.xml"),
        ("é" * 300 + ".xml", "é" * 98 + ".xml"),
    ],
)
def test_display_filename_keeps_a_short_printable_base_name(client_name: str | None, shown: str) -> None:
    assert display_filename(client_name) == shown


def test_the_server_picks_target_sites_by_the_prefix_the_task_uses() -> None:
    from backend.services.jobs import TARGET_SITE_PREFIX
    from sim.tasks.pointing import TARGET_SITE_PREFIX as task_prefix

    assert task_prefix == TARGET_SITE_PREFIX
