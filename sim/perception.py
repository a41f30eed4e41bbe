"""Perception modules: each turns the simulation state into one entry of the observation dict.

Every module declares its own observation space. The env composes the modules a task asks for.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol

import mujoco
import numpy as np
from gymnasium import spaces

from sim.body import FINGERTIP_SITE, INDEPENDENT_JOINTS, MUSCLES, BodyLandmarks, joint_name
from sim.bounds import bounded, check_bounds
from sim.physics import Physics
from sim.rendering import CameraView, OffscreenRenderer

EYE_CAMERA = "eye"
FOVEA_CAMERA = "fovea"
CHANNELS = ("r", "g", "b", "depth")
#: Observations that are images (channels first, in [-1, 1]): the eye's and the foveal view.
IMAGE_KEYS = ("vision", "fovea")


class Perception(Protocol):
    key: str
    """Name of this module's entry in the observation dict."""

    def space(self) -> spaces.Box: ...

    def reset(self, model: mujoco.MjModel, physics: Physics) -> None: ...

    def observe(self, model: mujoco.MjModel, physics: Physics) -> np.ndarray: ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class ProprioceptionConfig:
    """Joint angles, velocities and accelerations of the 5 DoF, 26 activations, fingertip position."""

    fingertip_relative_to_shoulder: bool = True
    """Report the fingertip relative to the shoulder instead of in world coordinates."""


class Proprioception:
    """Layout: 5 angles in [-1, 1] (scaled by joint range), 5 velocities (rad/s), 5 accelerations
    (rad/s²), 26 activations in [-1, 1], fingertip x, y, z (m)."""

    key = "proprioception"
    size = 3 * len(INDEPENDENT_JOINTS) + len(MUSCLES) + 3
    ACTIVATIONS = (3 * len(INDEPENDENT_JOINTS), 3 * len(INDEPENDENT_JOINTS) + len(MUSCLES))
    """Columns [start, stop) of the activations."""

    def __init__(self, model: mujoco.MjModel, landmarks: BodyLandmarks, config: ProprioceptionConfig, prefix: str):
        joints = [model.joint(prefix + joint_name(name)) for name in INDEPENDENT_JOINTS]
        self._qpos = np.array([j.qposadr[0] for j in joints])
        self._dof = np.array([j.dofadr[0] for j in joints])
        low, high = model.jnt_range[[j.id for j in joints]].T
        self._centre, self._half_range = (high + low) / 2, (high - low) / 2
        actuators = [model.actuator(prefix + name) for name in MUSCLES]
        self._act = np.array([model.actuator_actadr[a.id] for a in actuators])
        self._fingertip = model.site(prefix + FINGERTIP_SITE).id
        self._origin = landmarks.shoulder if config.fingertip_relative_to_shoulder else np.zeros(3)

    def space(self) -> spaces.Box:
        n = len(INDEPENDENT_JOINTS)
        low = np.full(self.size, -np.inf, dtype=np.float32)
        high = np.full(self.size, np.inf, dtype=np.float32)
        bounded = np.r_[0:n, 3 * n : 3 * n + len(MUSCLES)]
        low[bounded], high[bounded] = -1.0, 1.0
        return spaces.Box(low, high, dtype=np.float32)

    def reset(self, model: mujoco.MjModel, physics: Physics) -> None:
        pass

    def observe(self, model: mujoco.MjModel, physics: Physics) -> np.ndarray:
        state = physics.state
        out = np.empty(self.size, dtype=np.float32)
        n, m = len(self._qpos), len(self._act)
        angles = (state.qpos[self._qpos] - self._centre) / self._half_range
        out[:n] = np.minimum(np.maximum(angles, -1.0), 1.0)
        out[n : 2 * n] = state.qvel[self._dof]
        out[2 * n : 3 * n] = state.qacc[self._dof]
        out[3 * n : 3 * n + m] = 2.0 * state.act[self._act] - 1.0
        out[3 * n + m :] = state.site_xpos[self._fingertip] - self._origin
        return out

    def close(self) -> None:
        pass


@dataclass(frozen=True)
class VisionConfig:
    """The fixed eye camera (paper §4.1)."""

    channels: tuple[str, ...] = ("depth",)
    """Any subset of ``r``, ``g``, ``b``, ``depth``, in that order in the observation."""
    width_px: int = bounded(120, at_least=1, at_most=1024)
    height_px: int = bounded(80, at_least=1, at_most=1024)
    fovy_deg: float = bounded(80.0, above=0, at_most=170)
    """The eye's vertical field of view. The paper's 80° at 120 x 80 pixels is about 1.15 cm a pixel at 55 cm,
    so a 1 cm key is a pixel or two; a narrower field with more pixels sees finer, and less of the scene."""
    history_s: float | None = bounded(None, above=0, at_most=5)
    """Also stack the frame from this long ago (e.g. 0.1 s), for perceiving motion."""
    depth_range_m: float = bounded(2.0, above=0, at_most=100)
    """Depths from 0 to this map linearly onto [-1, 1]; farther is clipped."""

    def __post_init__(self) -> None:
        unknown = set(self.channels) - set(CHANNELS)
        if unknown or not self.channels or len(set(self.channels)) != len(self.channels):
            raise ValueError(f"vision channels must be distinct, non-empty and from {CHANNELS}; got {self.channels}")
        check_bounds(self)

    @property
    def ordered_channels(self) -> tuple[str, ...]:
        return tuple(c for c in CHANNELS if c in self.channels)


@dataclass(frozen=True)
class FoveaConfig(VisionConfig):
    """A second, narrow eye at the same place whose gaze follows the fingertip: the foveal view a human eye
    has and the paper's eye lacks. Its defaults, 64 x 64 pixels over 12°, are about a fifth of a degree a
    pixel (0.18 cm at 55 cm, against the paper eye's 1.15 cm; 11 cm across), so a key of 1 cm radius is some ten
    pixels across once the hand is within a few centimetres of it. The gaze is the fingertip's place, which the
    body knows from its own posture (not the target's, which only the eye may find)."""

    width_px: int = bounded(64, at_least=1, at_most=1024)
    height_px: int = bounded(64, at_least=1, at_most=1024)
    fovy_deg: float = bounded(12.0, above=0, at_most=170)


def colour_planes(config: VisionConfig, planes: int) -> list[int]:
    """Which of an image observation's ``planes`` (a frame's channels in ``ordered_channels`` order, then an older
    frame's) are colour rather than depth."""
    channels = config.ordered_channels
    return [plane for plane in range(planes) if channels[plane % len(channels)] != "depth"]


#: Geom groups the eye draws: task and device objects, and the arm's simple shapes.
EYE_GEOM_GROUPS = (2, 5)


class Vision:
    """Channels-first float32 image ``(C, H, W)`` in [-1, 1]; with a history, the current frame's
    channels come first and the older frame's follow."""

    key = "vision"
    camera = EYE_CAMERA

    def __init__(self, model: mujoco.MjModel, config: VisionConfig, control_period_s: float):
        self.config = config
        channels = config.ordered_channels
        self._colour = [CHANNELS.index(c) for c in channels if c != "depth"]
        self._wants_depth = "depth" in channels
        view = CameraView(
            camera=self.camera,
            width_px=config.width_px,
            height_px=config.height_px,
            geom_groups=EYE_GEOM_GROUPS,
            rgb=bool(self._colour),
            depth=self._wants_depth,
        )
        self._model, self._view = model, view
        # The GL context is made at the first frame, so an eye that shares another's never makes its own.
        self._renderer: OffscreenRenderer | None = None
        self._shared_from: Vision | None = None
        self._placed: mujoco.MjData | None = None
        """A copy of the state to draw, with the bodies placed where they are now (the env's own stays as is)."""
        self._lag_steps = 0 if config.history_s is None else max(1, round(config.history_s / control_period_s))
        self._frames: deque[np.ndarray] = deque(maxlen=self._lag_steps + 1)
        self._stack = 2 if self._lag_steps else 1

    def share_eye(self, other: Vision) -> None:
        """Render with ``other``'s renderer from now on: environments of one model in one process then draw in one
        GL context, without switching contexts between them. Each still draws its own model and state; ``other``
        must outlive this one and see with the same eye."""
        if other is self:
            return
        if other._view != self._view:
            raise ValueError("only eyes of the same view can share a renderer")
        self.close()
        self._shared_from = other

    def renderer(self) -> OffscreenRenderer:
        """The renderer this eye draws with (its own, made now if need be, or the one it shares)."""
        if self._shared_from is not None:
            return self._shared_from.renderer()
        if self._renderer is None:
            self._renderer = OffscreenRenderer(self._model, self._view)
        return self._renderer

    def space(self) -> spaces.Box:
        c = self.config
        shape = (len(c.channels) * self._stack, c.height_px, c.width_px)
        return spaces.Box(-1.0, 1.0, shape=shape, dtype=np.float32)

    def _frame(self, model: mujoco.MjModel, physics: Physics) -> np.ndarray:
        # The last physics step placed the bodies before it integrated, and the task has moved its mocap bodies
        # (a new target) since: draw a copy with everything placed where it is now, or the eye sees the old
        # target for a step. The copy leaves the positions the task and the recorders read as they were.
        if self._placed is None:
            self._placed = mujoco.MjData(model)
        mujoco.mj_copyData(self._placed, model, physics.render_data())
        mujoco.mj_kinematics(model, self._placed)
        self._aim(model, self._placed)
        rgb, depth = self.renderer().render(model, self._placed)
        planes: list[np.ndarray] = []
        if rgb is not None:
            planes.extend(rgb[:, :, i].astype(np.float32) / 127.5 - 1.0 for i in self._colour)
        if depth is not None:
            planes.append(np.clip(depth / self.config.depth_range_m, 0.0, 1.0) * 2.0 - 1.0)
        return np.stack(planes).astype(np.float32)

    def _aim(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Turn the camera before a frame is drawn (the eye's stays as the scene fixes it)."""

    def reset(self, model: mujoco.MjModel, physics: Physics) -> None:
        self._frames.clear()

    def observe(self, model: mujoco.MjModel, physics: Physics) -> np.ndarray:
        frame = self._frame(model, physics)
        if not self._frames:
            self._frames.extend([frame] * (self._lag_steps + 1))
        else:
            self._frames.append(frame)
        if self._lag_steps:
            return np.concatenate([frame, self._frames[0]])
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class Fovea(Vision):
    """The foveal view (:class:`FoveaConfig`): drawn from the ``fovea`` camera, turned before each frame to
    look at the fingertip, with world +z up in the image."""

    key = "fovea"
    camera = FOVEA_CAMERA

    def __init__(self, model: mujoco.MjModel, config: FoveaConfig, control_period_s: float, prefix: str):
        super().__init__(model, config, control_period_s)
        self._camera_id = model.camera(FOVEA_CAMERA).id
        # The camera hangs from the world body, so its local position is its world position.
        self._position = model.cam_pos[self._camera_id].copy()
        self._fingertip = model.site(prefix + FINGERTIP_SITE).id

    def _aim(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        data.cam_xpos[self._camera_id] = self._position
        data.cam_xmat[self._camera_id] = look_at_matrix(self._position, data.site_xpos[self._fingertip])


def look_at_matrix(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Orientation (row-major 3 x 3, flattened) of a MuJoCo camera at ``eye`` looking at ``target`` with world +z
    up in the image; cameras look along their -z axis with +y up."""
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return np.column_stack([right, up, -forward]).flatten()


@dataclass(frozen=True)
class TactileConfig:
    """Fingertip touch: the normal force of contacts within the fingertip zone (N)."""


class Tactile:
    key = "tactile"

    def __init__(self, model: mujoco.MjModel, prefix: str):
        sensor = model.sensor(prefix + "fingertip_touch")
        self._address = int(sensor.adr[0])

    def space(self) -> spaces.Box:
        return spaces.Box(0.0, np.inf, shape=(1,), dtype=np.float32)

    def reset(self, model: mujoco.MjModel, physics: Physics) -> None:
        pass

    def observe(self, model: mujoco.MjModel, physics: Physics) -> np.ndarray:
        return np.array([max(physics.state.sensordata[self._address], 0.0)], dtype=np.float32)

    def close(self) -> None:
        pass


TargetFrame = Literal["eye", "fingertip", "eye_and_fingertip"]


class TargetPerception:
    """The current target as the eye would judge it: its centre (m, world axes) relative to the eye
    or to the fingertip — what one sees of hand and target together — and its radius (m).
    A stand-in for vision that learns much faster.

    A task whose goal moves or has more to it than one target (tracking: the target's velocity;
    remote driving: the car relative to its parking box) appends ``target_details()``, a vector
    of ``target_details_size`` values. Relative to ``eye_and_fingertip``, the centre relative to the
    fingertip comes last, after the eye's values. With ``fine_scale_m``, ``tanh((target - fingertip) /
    fine_scale_m)`` follows on each axis: the fine misalignment of the two when they are close.
    """

    key = "target"
    #: The leading values that mean the same for every task: the position and the radius.
    common_size = 4

    def __init__(
        self, model: mujoco.MjModel, task: object, relative_to: TargetFrame, prefix: str, fine_scale_m: float = 0.0
    ):
        if not hasattr(task, "target_position") or not hasattr(task, "target_radius_m"):
            raise ValueError(f"{type(task).__name__} has no target to perceive; drop the target perception")
        if relative_to not in ("eye", "fingertip", "eye_and_fingertip"):
            raise ValueError(
                f"target perception is relative to 'eye', 'fingertip' or 'eye_and_fingertip', not {relative_to!r}"
            )
        self._task = task
        # The eye hangs from the world body, so its local position is its world position.
        self._eye = model.cam_pos[model.camera(EYE_CAMERA).id].copy()
        if fine_scale_m < 0:
            raise ValueError(f"the target's fine scale must be positive (or 0: none), not {fine_scale_m}")
        self._fingertip = model.site(prefix + FINGERTIP_SITE).id if relative_to != "eye" or fine_scale_m else None
        self._from_eye = relative_to != "fingertip"
        self._both = relative_to == "eye_and_fingertip"
        self._fine_scale_m = fine_scale_m
        self._details = int(getattr(task, "target_details_size", 0))
        self._size = 4 + self._details + (3 if self._both else 0) + (3 if fine_scale_m else 0)
        self._target_details: Callable[[], np.ndarray] | None = getattr(task, "target_details", None)

    def space(self) -> spaces.Box:
        return spaces.Box(-np.inf, np.inf, shape=(self._size,), dtype=np.float32)

    def reset(self, model: mujoco.MjModel, physics: Physics) -> None:
        pass

    def observe(self, model: mujoco.MjModel, physics: Physics) -> np.ndarray:
        task = self._task
        out = np.empty(self._size, dtype=np.float32)
        fingertip = physics.state.site_xpos[self._fingertip] if self._fingertip is not None else None
        out[:3] = task.target_position - (self._eye if self._from_eye or fingertip is None else fingertip)
        out[3] = task.target_radius_m
        if self._details and self._target_details is not None:
            out[4 : 4 + self._details] = self._target_details()
        if self._both and fingertip is not None:
            out[4 + self._details : 7 + self._details] = task.target_position - fingertip
        if self._fine_scale_m and fingertip is not None:
            out[-3:] = np.tanh((task.target_position - fingertip) / self._fine_scale_m)
        return out

    def close(self) -> None:
        pass
