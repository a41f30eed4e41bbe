"""Placing a stored device in a task's scene."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from sim.devices.compile import load_device_spec


def attach_device(
    spec: Any,
    path: Path,
    origin: Any,
    euler_deg: Any,
    prefix: str,
    *,
    touchable: bool = False,
    prepare: Callable[[Any], None] | None = None,
) -> None:
    """Attach the device stored at ``path`` to ``spec``'s world under ``prefix``, its origin at ``origin`` (world,
    m), turned by MJCF euler angles ``euler_deg`` (x, y, z, rotating axes).

    The eye camera sees what MJCF shows by default (geoms of groups 0-2, as the upload's preview draws them):
    they join the eye's group of task objects; geoms of the hidden groups stay hidden.

    ``touchable``: the device's collision geoms (those with a ``contype`` or ``conaffinity``) collide with the
    fingertip (:data:`sim.assets.CONTACT_TYPE`) and not with one another, as the built-in devices' do, so that a
    button's cap can sit in a hole of its panel; otherwise the arm passes through the device. ``prepare`` may add
    to the device's own spec (sites, sensors) before it is attached.
    """
    import mujoco
    import numpy as np

    from sim.assets import CONTACT_AFFINITY, CONTACT_TYPE
    from sim.devices.preview import PREVIEW_GEOM_GROUPS
    from sim.perception import EYE_GEOM_GROUPS

    device = load_device_spec(path)
    if prepare is not None:
        prepare(device)
    for geom in device.geoms:
        if geom.group in PREVIEW_GEOM_GROUPS:
            geom.group = EYE_GEOM_GROUPS[0]
        if touchable and (geom.contype or geom.conaffinity):
            geom.contype, geom.conaffinity = CONTACT_TYPE, CONTACT_AFFINITY
        elif not touchable:
            geom.contype, geom.conaffinity = 0, 0
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, np.radians(euler_deg), "xyz")
    frame = spec.worldbody.add_frame(pos=np.asarray(origin, dtype=float), quat=quat)
    spec.attach(device, prefix=prefix, frame=frame)
