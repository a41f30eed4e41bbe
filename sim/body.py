"""The simulated user's body: MyoArm (MoBL-ARMS) reduced to the paper's configuration.

The model comes from the ``myo-sim`` package and is edited in memory with ``mujoco.MjSpec``:
wrist and finger joints are frozen (index finger extended, the other fingers flexed), only the
paper's 26 shoulder and elbow muscles and their tendons remain, everything that only served the
removed parts (sites, wrap geoms, meshes, contact pairs) goes, and the body is turned so that it
faces +x with +y to its left and +z up.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass, field

import mujoco
import numpy as np

#: The five independent degrees of freedom of the paper (§4.1), in observation order.
INDEPENDENT_JOINTS: tuple[str, ...] = (
    "elv_angle",
    "shoulder_elv",
    "shoulder_rot",
    "elbow_flexion",
    "pro_sup",
)

#: The 26 muscles that actuate shoulder and elbow, in action order.
MUSCLES: tuple[str, ...] = (
    "DELT1", "DELT2", "DELT3", "SUPSP", "INFSP", "SUBSC", "TMIN", "TMAJ", "PECM1", "PECM2",
    "PECM3", "LAT1", "LAT2", "LAT3", "CORB", "TRIlong", "TRIlat", "TRImed", "ANC", "SUP",
    "BIClong", "BICshort", "BRA", "BRD", "PT", "PQ",
)  # fmt: skip

#: Body that carries the fingertip site (distal phalanx of the index finger).
FINGERTIP_BODY = "distph2_r"
FINGERTIP_SITE = "fingertip"
#: Body whose origin is the glenohumeral joint centre, the reference point of task layouts.
SHOULDER_BODY = "humerus_r"
TORSO_TOP_BODY = "clavicle_r"
#: Geom group of the arm's simple shapes (capsules, ellipsoids) that the eye camera draws.
EYE_BODY_GROUP = 5

#: Rotation about +z that turns MyoArm (facing -y) to face +x.
_FACE_PLUS_X_QUAT = (np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5))


def _default_frozen_angles() -> dict[str, float]:
    flexion = {"mcp{}_flexion_r": 1.35, "pm{}_flexion": 1.45, "md{}_flexion": 1.0}
    angles: dict[str, float] = {}
    for digit in (3, 4, 5):
        for pattern, angle in flexion.items():
            angles[pattern.format(digit)] = angle
    # MyoArm spells a few finger joints without the ``_r`` suffix.
    angles = {_myoarm_joint_name(name): angle for name, angle in angles.items()}
    angles.update({"cmc_flexion": 0.5, "mp_flexion_r": 0.6, "ip_flexion_r": 0.5})
    return angles


def _myoarm_joint_name(name: str) -> str:
    irregular = {"pm4_flexion_r": "pm4_flexion", "md3_flexion_r": "md3_flexion"}
    if not name.endswith("_r"):
        name += "_r"
    return irregular.get(name, name)


@dataclass(frozen=True)
class BodyConfig:
    """How the arm is built; the defaults reproduce the paper's model."""

    timestep_s: float = 0.002
    """Physics step (paper §4.1: 2 ms)."""
    frozen_joint_angles_rad: dict[str, float] = field(default_factory=_default_frozen_angles)
    """Angles at which removed wrist and finger joints are frozen; unlisted ones freeze at 0."""
    fingertip_radius_m: float = 0.008
    """Radius of the fingertip's contact sphere and touch-sensor zone."""

    def __hash__(self) -> int:
        return hash((self.timestep_s, tuple(sorted(self.frozen_joint_angles_rad.items())), self.fingertip_radius_m))


def _quat_from_axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, np.asarray(axis, dtype=float), angle)
    return quat


def _freeze_joint(spec: mujoco.MjSpec, joint: mujoco.MjsJoint, angle: float) -> None:
    """Delete a hinge joint, leaving its child body rotated by ``angle`` about the joint axis."""
    body = joint.parent
    if angle:
        rotation = _quat_from_axis_angle(joint.axis, angle)
        # Rotate about the joint anchor: p' = p + R_body (a - R a), q' = q * R.
        rotated_anchor = np.zeros(3)
        mujoco.mju_rotVecQuat(rotated_anchor, np.asarray(joint.pos, dtype=float), rotation)
        shift = np.zeros(3)
        mujoco.mju_rotVecQuat(shift, np.asarray(joint.pos) - rotated_anchor, np.asarray(body.quat, dtype=float))
        body.pos = np.asarray(body.pos) + shift
        new_quat = np.zeros(4)
        mujoco.mju_mulQuat(new_quat, np.asarray(body.quat, dtype=float), rotation)
        body.quat = new_quat
    spec.delete(joint)


_EMPTY_PREFIX_WARNING = "empty prefix"


def _forward_warning(message: str) -> None:
    # myo-sim attaches its parts with empty prefixes, which only matters when saving XML; MuJoCo
    # would print that and append it to MUJOCO_LOG.TXT in the working directory on every build.
    if _EMPTY_PREFIX_WARNING not in message:
        warnings.warn(f"MuJoCo: {message}", RuntimeWarning, stacklevel=2)


@functools.cache
def _myoarm_spec() -> mujoco.MjSpec:
    from myo_sim.build.compose import build_spec

    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(_forward_warning)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*empty prefix.*", category=UserWarning)
            return build_spec("myoarm_r")
    finally:
        mujoco.set_mju_user_warning(previous)


@functools.cache
def _reduced_spec(config: BodyConfig) -> mujoco.MjSpec:
    spec = _myoarm_spec().copy()
    spec.option.timestep = config.timestep_s
    spec.modelname = "simuser_arm"

    kept_joints = {_myoarm_joint_name(name) for name in INDEPENDENT_JOINTS}
    kept_joints |= {eq.name1 for eq in spec.equalities} | {eq.name2 for eq in spec.equalities}
    for joint in list(spec.joints):
        if joint.name not in kept_joints:
            _freeze_joint(spec, joint, config.frozen_joint_angles_rad.get(joint.name, 0.0))

    muscles = set(MUSCLES)
    for actuator in list(spec.actuators):
        if actuator.name not in muscles:
            spec.delete(actuator)
    kept_tendons = {actuator.target for actuator in spec.actuators}
    for tendon in list(spec.tendons):
        if tendon.name not in kept_tendons:
            spec.delete(tendon)

    # Deleting is much slower once a spec has been compiled, so read the wrap paths from the spec.
    used_sites, used_geoms = set(), set()
    for tendon in spec.tendons:
        for wrap in tendon.path:
            if wrap.type == mujoco.mjtWrap.mjWRAP_SITE:
                used_sites.add(wrap.target.name)
            elif wrap.type in (mujoco.mjtWrap.mjWRAP_SPHERE, mujoco.mjtWrap.mjWRAP_CYLINDER):
                used_geoms.add(wrap.target.name)
                if wrap.sidesite is not None:
                    used_sites.add(wrap.sidesite.name)
    for site in list(spec.sites):
        if site.name not in used_sites:
            spec.delete(site)
    for pair in list(spec.pairs):
        spec.delete(pair)
    for exclude in list(spec.excludes):
        spec.delete(exclude)
    for camera in list(spec.cameras):
        spec.delete(camera)
    for light in list(spec.lights):
        spec.delete(light)
    for geom in list(spec.geoms):
        is_wrap = geom.group == 3
        in_world = geom.parent.name == "world"
        if in_world or (is_wrap and geom.name not in used_geoms):
            spec.delete(geom)
            continue
        # The arm moves freely through itself and the torso; only the fingertip touches things.
        geom.contype = 0
        geom.conaffinity = 0
        if geom.group == 4 and _is_arm(geom.parent):
            geom.group = EYE_BODY_GROUP
    used_meshes = {geom.meshname for geom in spec.geoms if geom.type == mujoco.mjtGeom.mjGEOM_MESH}
    for mesh in list(spec.meshes):
        if mesh.name not in used_meshes:
            spec.delete(mesh)
    _add_fingertip(spec, config)
    root = spec.worldbody.first_body()
    root.quat = _FACE_PLUS_X_QUAT
    return spec


def _is_arm(body: mujoco.MjsBody) -> bool:
    while body.name != "world":
        if body.name == SHOULDER_BODY:
            return True
        body = body.parent
    return False


def _add_fingertip(spec: mujoco.MjSpec, config: BodyConfig) -> None:
    """Put the end-effector site at the far end of the index finger's distal phalanx."""
    distal = spec.body(FINGERTIP_BODY)
    mesh_geom = next(g for g in distal.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH)
    model = spec.compile()
    geom_id = model.geom(mesh_geom.name).id
    mesh_id = model.geom_dataid[geom_id]
    start = model.mesh_vertadr[mesh_id]
    vertices = model.mesh_vert[start : start + model.mesh_vertnum[mesh_id]]
    # Mesh vertices are in the geom frame; bring them into the body frame.
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, model.geom_quat[geom_id])
    in_body = vertices @ rotation.reshape(3, 3).T + model.geom_pos[geom_id]
    tip = in_body[np.argmax(np.linalg.norm(in_body, axis=1))]
    inward = -tip / np.linalg.norm(tip) * config.fingertip_radius_m
    centre = tip + inward
    distal.add_site(
        name=FINGERTIP_SITE,
        pos=centre,
        size=[config.fingertip_radius_m * 1.5, 0, 0],
        group=4,
        rgba=[0.9, 0.2, 0.2, 1],
    )
    distal.add_geom(
        name="fingertip_pad",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        pos=centre,
        size=[config.fingertip_radius_m, 0, 0],
        group=EYE_BODY_GROUP,
        contype=1,
        conaffinity=1,
        rgba=[0.85, 0.7, 0.6, 1],
        mass=0,
    )
    spec.add_sensor(
        name="fingertip_touch",
        type=mujoco.mjtSensor.mjSENS_TOUCH,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname=FINGERTIP_SITE,
    )


def arm_spec(config: BodyConfig = BodyConfig()) -> mujoco.MjSpec:
    """A fresh copy of the reduced arm, ready to be attached into a scene.

    The expensive part (building MyoArm and pruning it) runs once per process and config.
    """
    return _reduced_spec(config).copy()


def joint_name(name: str) -> str:
    """The MyoArm name of one of the paper's joints (``elv_angle`` -> ``elv_angle_r``)."""
    return _myoarm_joint_name(name)


@dataclass(frozen=True)
class BodyLandmarks:
    """World positions (m) of reference points at the initial posture, used to lay out tasks."""

    shoulder: np.ndarray
    """Centre of the glenohumeral joint."""
    torso_top: np.ndarray
    """Top of the sternum on the body's midline (where the clavicles meet it)."""


@functools.cache
def landmarks(config: BodyConfig = BodyConfig()) -> BodyLandmarks:
    model = _reduced_spec(config).copy().compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    torso_top = data.body(TORSO_TOP_BODY).xpos.copy()
    torso_top[1] = 0.0
    return BodyLandmarks(shoulder=data.body(SHOULDER_BODY).xpos.copy(), torso_top=torso_top)
