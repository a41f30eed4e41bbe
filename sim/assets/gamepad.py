"""A gamepad whose left thumb stick is a spring-centred, jointed stick.

The spec's origin is the stick's pivot on the gamepad's top face; the gamepad's body extends to
the pivot's right (-y), where the right stick and face buttons sit. The stick tilts about the
lateral axis: a positive angle moves its knob forward (+x). Names: ``stick`` (body), ``tilt``
(hinge), ``knob`` (geom), ``knob_touch`` (site and touch sensor: the normal force of contacts on
the knob).
"""

from __future__ import annotations

import mujoco
import numpy as np

from sim.assets import CONTACT_AFFINITY, CONTACT_TYPE, DEVICE_GEOM_GROUP

SHELL_SIZE_M = (0.05, 0.08, 0.015)
"""Half extents (depth, width, height) of the gamepad's shell."""
SHELL_CENTRE_M = (0.0, -0.05, -0.015)
"""Centre of the shell relative to the left stick's pivot."""
GRIP_RADIUS_M = 0.025
SHAFT_LENGTH_M = 0.02
SHAFT_RADIUS_M = 0.005
KNOB_RADIUS_M = 0.014
STICK_MASS_KG = 0.01
TOUCH_MARGIN_M = 0.004
"""The touch zone reaches this far beyond the knob's surface."""
SHELL_RGBA = (0.35, 0.35, 0.38, 1.0)
KNOB_RGBA = (0.85, 0.85, 0.85, 1.0)


def knob_height_m() -> float:
    """Height of the knob's centre above the pivot, with the stick upright."""
    return SHAFT_LENGTH_M + KNOB_RADIUS_M


def get_spec(
    max_tilt_rad: float, stiffness_nm_per_rad: float, damping_nms_per_rad: float, armature_kgm2: float
) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    world = spec.worldbody
    visual = {"group": DEVICE_GEOM_GROUP, "rgba": SHELL_RGBA, "contype": 0, "conaffinity": 0}
    world.add_geom(
        name="shell",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=SHELL_SIZE_M,
        pos=SHELL_CENTRE_M,
        **{**visual, "contype": CONTACT_TYPE, "conaffinity": CONTACT_AFFINITY},
    )
    shell_x, shell_y, shell_z = SHELL_CENTRE_M
    for side in (-1, 1):
        grip_y = shell_y + side * SHELL_SIZE_M[1]
        world.add_geom(
            name=f"grip_{'left' if side > 0 else 'right'}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[GRIP_RADIUS_M, 0.03, 0],
            pos=[shell_x - 0.03, grip_y, shell_z],
            quat=[np.sqrt(0.5), 0, np.sqrt(0.5), 0],
            **visual,
        )
    # The right stick and the face buttons are scenery.
    world.add_geom(
        name="right_stick",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[KNOB_RADIUS_M, 0.008, 0],
        pos=[-0.02, -0.06, 0.008],
        **{**visual, "rgba": KNOB_RGBA},
    )
    for index, offset in enumerate(((0.02, -0.10), (0.0, -0.12), (0.0, -0.08), (-0.02, -0.10))):
        world.add_geom(
            name=f"face_button_{index}",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[0.006, 0.003, 0],
            pos=[*offset, 0.002],
            **visual,
        )

    stick = world.add_body(name="stick")
    stick.add_joint(
        name="tilt",
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=[0.0, 1.0, 0.0],
        range=[-max_tilt_rad, max_tilt_rad],
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        stiffness=stiffness_nm_per_rad,
        damping=damping_nms_per_rad,
        armature=armature_kgm2,
    )
    stick.add_geom(
        name="shaft",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[SHAFT_RADIUS_M, SHAFT_LENGTH_M / 2, 0],
        pos=[0, 0, SHAFT_LENGTH_M / 2],
        mass=STICK_MASS_KG / 2,
        **visual,
    )
    knob_centre = [0.0, 0.0, knob_height_m()]
    stick.add_geom(
        name="knob",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[KNOB_RADIUS_M, 0, 0],
        pos=knob_centre,
        mass=STICK_MASS_KG / 2,
        **{**visual, "rgba": KNOB_RGBA, "contype": CONTACT_TYPE, "conaffinity": CONTACT_AFFINITY},
    )
    stick.add_site(name="knob_touch", pos=knob_centre, size=[KNOB_RADIUS_M + TOUCH_MARGIN_M, 0, 0], group=4)
    spec.add_sensor(
        name="knob_touch", type=mujoco.mjtSensor.mjSENS_TOUCH, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="knob_touch"
    )
    return spec
