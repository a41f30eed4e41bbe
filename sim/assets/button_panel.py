"""A vertical panel with a row of spring-loaded push buttons and a screen above them.

The spec's origin is the centre of the button row on the panel's front face; the panel faces the
user (-x), so pushing a button moves it away (+x). Each button ``i`` is a body ``button_<i>`` on a
slide joint ``button_<i>`` with a return spring and a travel limit; its cap ``cap_<i>`` collides
with the fingertip, and the touch sensor ``touch_<i>`` (on the site of that name) reads the normal
force of contacts on the cap. The screen ``screen`` sits ``screen_up_m`` above the row; a task
shows a stimulus by colouring it.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from sim.assets import CONTACT_AFFINITY, CONTACT_TYPE, DEVICE_GEOM_GROUP, new_spec

CAP_HALF_THICKNESS_M = 0.008
REST_GAP_M = 0.002
"""Gap between a fully pressed cap and the panel."""
BUTTON_MASS_KG = 0.01
TOUCH_MARGIN_M = 0.004
"""The touch zone reaches this far beyond the cap."""
PANEL_THICKNESS_M = 0.02
PANEL_MARGIN_M = 0.06
"""The panel extends this far beyond the outer buttons and the screen."""
SCREEN_HALF_SIZE_M = (0.10, 0.06)
"""Half width and half height of the screen."""
SCREEN_THICKNESS_M = 0.004
PANEL_RGBA = (0.55, 0.55, 0.58, 1.0)
SCREEN_OFF_RGBA = (0.05, 0.05, 0.05, 1.0)
#: Turns a cylinder's axis from z to x, so that a cap's face looks at the user.
_Z_TO_X = (np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0)


def cap_face_offset_m(travel_m: float) -> float:
    """How far a resting cap's front face stands out from the panel (towards the user)."""
    return travel_m + REST_GAP_M + 2 * CAP_HALF_THICKNESS_M


def get_spec(
    lateral_positions_m: Sequence[float],
    colours_rgba: Sequence[Sequence[float]],
    button_radius_m: float,
    travel_m: float,
    stiffness_n_per_m: float,
    damping_ns_per_m: float,
    screen_up_m: float,
) -> mujoco.MjSpec:
    """Buttons at ``lateral_positions_m`` (+y, the user's left, positive) in ``colours_rgba``."""
    spec = new_spec()
    world = spec.worldbody
    half_width = max(abs(y) for y in lateral_positions_m) + button_radius_m + PANEL_MARGIN_M
    bottom = -button_radius_m - PANEL_MARGIN_M
    top = screen_up_m + SCREEN_HALF_SIZE_M[1] + PANEL_MARGIN_M
    world.add_geom(
        name="panel",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[PANEL_THICKNESS_M / 2, half_width, (top - bottom) / 2],
        pos=[PANEL_THICKNESS_M / 2, 0.0, (top + bottom) / 2],
        rgba=PANEL_RGBA,
        group=DEVICE_GEOM_GROUP,
        contype=CONTACT_TYPE,
        conaffinity=CONTACT_AFFINITY,
    )
    world.add_geom(
        name="screen",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[SCREEN_THICKNESS_M / 2, *SCREEN_HALF_SIZE_M],
        pos=[-SCREEN_THICKNESS_M / 2, 0.0, screen_up_m],
        rgba=SCREEN_OFF_RGBA,
        group=DEVICE_GEOM_GROUP,
        contype=0,
        conaffinity=0,
    )
    cap_x = -(travel_m + REST_GAP_M + CAP_HALF_THICKNESS_M)
    for index, (lateral, rgba) in enumerate(zip(lateral_positions_m, colours_rgba, strict=True)):
        button = world.add_body(name=f"button_{index}", pos=[0.0, lateral, 0.0])
        button.add_joint(
            name=f"button_{index}",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[1.0, 0.0, 0.0],
            range=[0.0, travel_m],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            stiffness=stiffness_n_per_m,
            damping=damping_ns_per_m,
        )
        button.add_geom(
            name=f"cap_{index}",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[button_radius_m, CAP_HALF_THICKNESS_M, 0.0],
            pos=[cap_x, 0.0, 0.0],
            quat=_Z_TO_X,
            mass=BUTTON_MASS_KG,
            rgba=rgba,
            group=DEVICE_GEOM_GROUP,
            contype=CONTACT_TYPE,
            conaffinity=CONTACT_AFFINITY,
        )
        zone = button_radius_m + TOUCH_MARGIN_M
        button.add_site(
            name=f"touch_{index}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=[cap_x, 0.0, 0.0],
            size=[CAP_HALF_THICKNESS_M + TOUCH_MARGIN_M, zone, zone],
            group=4,
        )
        spec.add_sensor(
            name=f"touch_{index}",
            type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"touch_{index}",
        )
    return spec
