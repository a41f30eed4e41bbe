"""A toy car on a straight track across a table, and a parking box on the same track.

The spec's origin is the track's centre on the table's top. The car slides along the track on
the joint ``drive`` (position 0 at the centre, positive to the user's right, -y) between the
track's ends, and the motor ``drive`` pushes it with a force of ``car_mass_kg`` × ctrl, so ctrl
is the car's commanded acceleration (m/s²). The joint's damping (``car_mass_kg`` × the drag rate)
slows the car in proportion to its speed. The parking box ``target`` is a mocap body that the
task moves along the track. Nothing here collides.
"""

from __future__ import annotations

import mujoco

from sim.assets import DEVICE_GEOM_GROUP, new_spec

TABLE_DEPTH_M = 0.30
TABLE_THICKNESS_M = 0.03
TABLE_MARGIN_M = 0.10
"""The table extends this far beyond each end of the track."""
TRACK_WIDTH_M = 0.02
MARK_THICKNESS_M = 0.002
"""Height of the painted track and parking box above the table."""
CAR_SIZE_M = (0.04, 0.035, 0.02)
"""Half extents (depth, length, height) of the car's body."""
WHEEL_RADIUS_M = 0.012
TARGET_DEPTH_M = 0.12
TABLE_RGBA = (0.6, 0.6, 0.6, 1.0)
TRACK_RGBA = (0.1, 0.6, 0.2, 1.0)
TARGET_RGBA = (0.1, 0.8, 0.2, 1.0)
CAR_RGBA = (0.9, 0.1, 0.1, 1.0)
WHEEL_RGBA = (0.1, 0.1, 0.1, 1.0)


def car_travel_m(track_length_m: float) -> float:
    """How far the car's centre can move from the track's centre either way."""
    return track_length_m / 2 - CAR_SIZE_M[1]


def get_spec(track_length_m: float, target_length_m: float, car_mass_kg: float, drag_per_s: float) -> mujoco.MjSpec:
    spec = new_spec()
    world = spec.worldbody
    scenery = {"group": DEVICE_GEOM_GROUP, "contype": 0, "conaffinity": 0}
    world.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[TABLE_DEPTH_M / 2, track_length_m / 2 + TABLE_MARGIN_M, TABLE_THICKNESS_M / 2],
        pos=[0, 0, -TABLE_THICKNESS_M / 2],
        rgba=TABLE_RGBA,
        **scenery,
    )
    world.add_geom(
        name="track",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[TRACK_WIDTH_M / 2, track_length_m / 2, MARK_THICKNESS_M / 2],
        pos=[0, 0, MARK_THICKNESS_M / 2],
        rgba=TRACK_RGBA,
        **scenery,
    )
    target = world.add_body(name="target", mocap=True)
    target.add_geom(
        name="target",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[TARGET_DEPTH_M / 2, target_length_m / 2, MARK_THICKNESS_M],
        pos=[0, 0, MARK_THICKNESS_M],
        rgba=TARGET_RGBA,
        **scenery,
    )

    car = world.add_body(name="car", pos=[0, 0, WHEEL_RADIUS_M + CAR_SIZE_M[2]])
    travel = car_travel_m(track_length_m)
    car.add_joint(
        name="drive",
        type=mujoco.mjtJoint.mjJNT_SLIDE,
        axis=[0.0, -1.0, 0.0],
        range=[-travel, travel],
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        damping=car_mass_kg * drag_per_s,
    )
    car.add_geom(
        name="body", type=mujoco.mjtGeom.mjGEOM_BOX, size=CAR_SIZE_M, mass=car_mass_kg, rgba=CAR_RGBA, **scenery
    )
    for index, (x, y) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        car.add_geom(
            name=f"wheel_{index}",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[WHEEL_RADIUS_M, 0.005, 0],
            pos=[x * CAR_SIZE_M[0], y * (CAR_SIZE_M[1] - WHEEL_RADIUS_M), -CAR_SIZE_M[2]],
            quat=[0.7071067811865476, 0.7071067811865476, 0, 0],
            mass=0,
            rgba=WHEEL_RGBA,
            **scenery,
        )
    spec.add_actuator(
        name="drive",
        target="drive",
        trntype=mujoco.mjtTrn.mjTRN_JOINT,
        gear=[car_mass_kg, 0, 0, 0, 0, 0],
        ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE,
    )
    return spec
