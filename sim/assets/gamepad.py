"""A gamepad whose left thumb stick is a spring-centred, jointed stick.

The spec's origin is the stick's pivot on the gamepad's top face; the gamepad's body extends to
the pivot's right (-y), where the right stick and face buttons sit. The stick tilts about the
lateral axis: a positive angle moves its knob forward (+x). Names: ``stick`` (body), ``tilt``
(hinge), ``knob`` (geom), ``knob_touch`` (site and touch sensor: the normal force of contacts on
the knob).

The knob's cap is a ball (``"ball"``) or, as on the thumb sticks of real gamepads, a shallow cup
(``"cup"``): a short disc with a raised rim around its top, ``rim_<i>``. A fingertip resting in the
cup tilts the stick either way by moving a centimetre forward or back against the rim, while a ball
can only be pushed from the side the push goes away from. The ``knob_touch`` site sits at the ball's
centre or at the middle of the cup's floor: the point a fingertip aims for.
"""

from __future__ import annotations

import mujoco
import numpy as np

from sim.assets import CONTACT_AFFINITY, CONTACT_TYPE, DEVICE_GEOM_GROUP, new_spec

SHELL_SIZE_M = (0.05, 0.08, 0.015)
"""Half extents (depth, width, height) of the gamepad's shell."""
SHELL_CENTRE_M = (0.0, -0.05, -0.015)
"""Centre of the shell relative to the left stick's pivot."""
GRIP_RADIUS_M = 0.025
SHAFT_LENGTH_M = 0.02
SHAFT_RADIUS_M = 0.005
KNOB_RADIUS_M = 0.014
CUP_HALF_HEIGHT_M = 0.004
"""Half height of the cup's disc (its radius is the ball's, KNOB_RADIUS_M)."""
RIM_RADIUS_M = 0.012
"""Radius of the circle the rim's tube follows, on the disc's top face."""
RIM_TUBE_RADIUS_M = 0.0025
RIM_SEGMENTS = 12
"""Capsules that make the rim."""
CAPS = ("ball", "cup")
STICK_MASS_KG = 0.01
TOUCH_MARGIN_M = 0.004
"""The touch zone reaches this far beyond the knob's surface."""
SHELL_RGBA = (0.35, 0.35, 0.38, 1.0)
KNOB_RGBA = (0.85, 0.85, 0.85, 1.0)


def knob_height_m(cap: str = "ball") -> float:
    """Height of the knob's point (the ball's centre, the cup's floor) above the pivot, with the stick upright."""
    return SHAFT_LENGTH_M + (KNOB_RADIUS_M if cap == "ball" else 2 * CUP_HALF_HEIGHT_M)


def touch_radius_m(cap: str = "ball") -> float:
    """Radius of the touch zone around the knob's point: the cap's farthest surface and TOUCH_MARGIN_M."""
    if cap == "ball":
        return KNOB_RADIUS_M + TOUCH_MARGIN_M
    # The disc's lower rim lies farther than the rim tube's top.
    return float(np.hypot(KNOB_RADIUS_M, 2 * CUP_HALF_HEIGHT_M)) + TOUCH_MARGIN_M


def get_spec(
    max_tilt_rad: float,
    stiffness_nm_per_rad: float,
    damping_nms_per_rad: float,
    armature_kgm2: float,
    cap: str = "ball",
) -> mujoco.MjSpec:
    if cap not in CAPS:
        raise ValueError(f"unknown stick cap {cap!r}; valid: {', '.join(map(repr, CAPS))}")
    spec = new_spec()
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
    touching = {**visual, "rgba": KNOB_RGBA, "contype": CONTACT_TYPE, "conaffinity": CONTACT_AFFINITY}
    knob_point = [0.0, 0.0, knob_height_m(cap)]
    if cap == "ball":
        stick.add_geom(
            name="knob", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[KNOB_RADIUS_M, 0, 0], pos=knob_point,
            mass=STICK_MASS_KG / 2, **touching,
        )  # fmt: skip
    else:
        stick.add_geom(
            name="knob", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[KNOB_RADIUS_M, CUP_HALF_HEIGHT_M, 0],
            pos=[0.0, 0.0, SHAFT_LENGTH_M + CUP_HALF_HEIGHT_M], mass=STICK_MASS_KG / 4, **touching,
        )  # fmt: skip
        corners = np.linspace(0.0, 2 * np.pi, RIM_SEGMENTS + 1)
        ring = np.stack([RIM_RADIUS_M * np.cos(corners), RIM_RADIUS_M * np.sin(corners),
                         np.full_like(corners, knob_point[2])], axis=1)  # fmt: skip
        for index in range(RIM_SEGMENTS):
            stick.add_geom(
                name=f"rim_{index}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[RIM_TUBE_RADIUS_M, 0, 0],
                fromto=[*ring[index], *ring[index + 1]], mass=STICK_MASS_KG / 4 / RIM_SEGMENTS, **touching,
            )  # fmt: skip
    stick.add_site(name="knob_touch", pos=knob_point, size=[touch_radius_m(cap), 0, 0], group=4)
    spec.add_sensor(
        name="knob_touch", type=mujoco.mjtSensor.mjSENS_TOUCH, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="knob_touch"
    )
    return spec
