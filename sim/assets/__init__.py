"""Interactive devices built from MuJoCo primitives with ``MjSpec``, one module each.

Each module's ``get_spec(...)`` returns a fresh spec with the device at its origin; a task attaches
it under a prefix. Device geoms that the finger may touch use :data:`CONTACT_TYPE` and
:data:`CONTACT_AFFINITY`: they collide with the fingertip pad (contype = conaffinity = 1, the only
arm geom that collides) but not with one another, so a pressed button or tilted stick costs one or
two contacts and nothing else.
"""

from __future__ import annotations

import mujoco

DEVICE_GEOM_GROUP = 2
"""Geom group of task objects and devices; the eye camera draws it."""
CONTACT_TYPE = 2
CONTACT_AFFINITY = 1


def new_spec() -> mujoco.MjSpec:
    """An empty spec whose angles are radians, as this package's ranges are: MjSpec, like MJCF, reads them in
    degrees unless told otherwise (the gamepad's ±0.35 rad stick once compiled to ±0.35°)."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    return spec
