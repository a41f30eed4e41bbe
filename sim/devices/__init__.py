"""Validation of a designer's device upload (see :mod:`sim.devices.mjcf`, where it all lives for now)."""

from sim.devices.mjcf import *  # noqa: F403
