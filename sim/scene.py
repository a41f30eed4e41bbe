"""Joins body, task objects and the eye camera into one compiled model, in memory."""

from __future__ import annotations

import copy
import functools
from dataclasses import dataclass

import mujoco
import numpy as np

from sim.body import BodyConfig, arm_spec, landmarks
from sim.perception import EYE_CAMERA, FOVEA_CAMERA, look_at_matrix

BODY_PREFIX = "user/"


@dataclass(frozen=True)
class EyeConfig:
    """Placement of the fixed egocentric camera."""

    height_above_torso_m: float = 0.20
    """Paper §4.1: 20 cm above the torso, about where the head is."""
    fovy_deg: float = 80.0
    """Vertical field of view; wide enough to see the whole target plane and the hand."""
    width_px: int = 120
    height_px: int = 80
    fovea_px: tuple[int, int] | None = None
    """The foveal camera's width and height (None: no fovea); it sits where the eye is."""
    fovea_fovy_deg: float = 12.0
    primitive_slices: int = 8
    """Slices drawn per sphere or capsule; few keep the eye's software rendering cheap."""


def _look_at_quat(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Quaternion of a camera at ``eye`` looking at ``target`` with world +z up in the image."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, look_at_matrix(eye, target))
    return quat


def scene_spec(
    task_spec: mujoco.MjSpec, task_prefix: str, focus: np.ndarray, body: BodyConfig, eye: EyeConfig
) -> mujoco.MjSpec:
    """The full scene: a light, the arm under ``user/``, the task under its prefix, the eye."""
    spec = mujoco.MjSpec()
    spec.modelname = "simuser"
    spec.option.timestep = body.timestep_s
    fovea_width, fovea_height = eye.fovea_px or (0, 0)
    spec.visual.global_.offwidth = max(eye.width_px, fovea_width)
    spec.visual.global_.offheight = max(eye.height_px, fovea_height)
    spec.visual.quality.offsamples = 0
    spec.visual.quality.numslices = eye.primitive_slices
    spec.visual.quality.numstacks = max(2, eye.primitive_slices // 2)
    spec.visual.quality.numquads = 1
    spec.visual.headlight.ambient = [0.4, 0.4, 0.4]
    spec.worldbody.add_light(name="sun", pos=[0.5, 0.0, 3.0], dir=[0.0, 0.0, -1.0], castshadow=False)
    spec.attach(arm_spec(body), prefix=BODY_PREFIX, frame=spec.worldbody.add_frame())
    spec.attach(task_spec, prefix=task_prefix, frame=spec.worldbody.add_frame())
    eye_pos = landmarks(body).torso_top + np.array([0.0, 0.0, eye.height_above_torso_m])
    quat = _look_at_quat(eye_pos, focus)
    spec.worldbody.add_camera(name=EYE_CAMERA, pos=eye_pos, quat=quat, fovy=eye.fovy_deg)
    if eye.fovea_px is not None:
        # Aimed as the eye here; `Fovea` turns it to the fingertip before each frame.
        spec.worldbody.add_camera(name=FOVEA_CAMERA, pos=eye_pos, quat=quat, fovy=eye.fovea_fovy_deg)
    return spec


@functools.cache
def _compiled(key: tuple) -> mujoco.MjModel:
    build, args = key[0], key[1:]
    return build(*args).compile()


def compile_cached(build, *args) -> mujoco.MjModel:
    """Compile ``build(*args)`` once per process and hand out private copies of the model.

    Each environment gets its own copy because tasks change model fields (such as a target's
    size) during an episode. ``args`` must be hashable.
    """
    return copy.copy(_compiled((build, *args)))
