"""Tracking (paper §4.3.1): keep the fingertip on a target that wanders over a plane.

The target (radius 5 cm) moves in the pointing task's 60 × 60 cm plane. Along each of the plane's
two axes its offset from the plane's centre is a mixture of sine waves,

    offset(t) = (size / 2) · Σ_i A_i sin(2π f_i t + φ_i) / Σ_i A_i

with amplitudes A_i uniform in [amplitude_min, amplitude_max], frequencies f_i uniform in
[0, f_max_hz] and phases φ_i uniform in [0, 2π), drawn per axis and episode. Dividing by Σ A_i
keeps the target inside the plane. With ``f_max_hz = 0`` the target stands still (the first
stage of the paper's curriculum).

Reward, eq. (6), with d the distance from the fingertip to the target's surface (0 inside)::

    r = -d

The environment subtracts the effort cost. Episodes last ``episode_s`` and end by truncation:
nothing in the observation tells the time, so the state at the limit is not final. The task has
no stateful information.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from gymnasium import spaces

from sim.body import BodyLandmarks
from sim.bounds import bounded, check_bounds
from sim.physics import SimState
from sim.tasks.base import TaskStep

TARGET_GEOM_GROUP = 2
"""Geom group of task objects; the eye camera draws it."""


@dataclass(frozen=True)
class TrackingConfig:
    """Tracking task parameters; defaults are the paper's (§4.3.1). The plane's placement is fixed
    when the scene is built; the other fields may change between episodes (a curriculum)."""

    plane_offset_forward_m: float = bounded(0.55, at_least=-2, at_most=2)
    """Distance of the target plane's centre in front of the shoulder (as in pointing)."""
    plane_offset_right_m: float = bounded(0.10, at_least=-2, at_most=2)
    """Distance of the target plane's centre to the right of the shoulder."""
    plane_width_m: float = bounded(0.60, at_least=0, at_most=2)
    plane_height_m: float = bounded(0.60, at_least=0, at_most=2)
    target_radius_m: float = bounded(0.05, above=0, at_most=0.5)
    sine_count: int = bounded(5, at_least=1, at_most=100)
    """Sine waves mixed per axis."""
    amplitude_min: float = bounded(1.0, above=0, at_most=1000)
    amplitude_max: float = bounded(5.0, above=0, at_most=1000)
    """Relative amplitudes are uniform in [amplitude_min, amplitude_max]."""
    f_max_hz: float = bounded(0.5, at_least=0, at_most=10)
    """Frequencies are uniform in [0, f_max_hz]; 0 keeps the target still."""
    episode_s: float = bounded(10.0, above=0, at_most=600)

    def __post_init__(self) -> None:
        check_bounds(self)
        if self.amplitude_min > self.amplitude_max:
            raise ValueError("amplitude_min must not exceed amplitude_max")


@dataclass(frozen=True)
class SineMixture:
    """The parameters of one axis of the target's path."""

    amplitudes: np.ndarray
    frequencies_hz: np.ndarray
    phases_rad: np.ndarray

    @classmethod
    def sample(cls, config: TrackingConfig, rng: np.random.Generator) -> SineMixture:
        n = config.sine_count
        return cls(
            amplitudes=rng.uniform(config.amplitude_min, config.amplitude_max, n),
            frequencies_hz=rng.uniform(0.0, config.f_max_hz, n),
            phases_rad=rng.uniform(0.0, 2 * math.pi, n),
        )

    def value(self, time_s: float) -> float:
        """The mixture at ``time_s``, scaled to [-1, 1] by the sum of the amplitudes."""
        angles = 2 * math.pi * self.frequencies_hz * time_s + self.phases_rad
        return float(self.amplitudes @ np.sin(angles) / self.amplitudes.sum())

    def rate(self, time_s: float) -> float:
        """d value / dt (1/s)."""
        omega = 2 * math.pi * self.frequencies_hz
        return float(self.amplitudes @ (omega * np.cos(omega * time_s + self.phases_rad)) / self.amplitudes.sum())


class TrackingTask:
    prefix = "tracking/"
    needs_contacts = False
    #: The target's velocity (m/s, world axes) follows its position in the target perception.
    target_details_size = 3

    def __init__(self, config: TrackingConfig, landmarks: BodyLandmarks):
        self.config = config
        # The body faces +x with +y to its left, so "right" is -y.
        offset = np.array([config.plane_offset_forward_m, -config.plane_offset_right_m, 0.0])
        self._plane_centre = landmarks.shoulder + offset
        self.target_position = self._plane_centre.copy()
        self.target_velocity = np.zeros(3)
        self.time_s = 0.0
        self.paths: tuple[SineMixture, SineMixture] | None = None
        """The lateral (+y, the body's left) and vertical (+z) mixtures of this episode."""
        self._mocap_id = -1
        self._geom_id = -1

    @property
    def target_radius_m(self) -> float:
        return self.config.target_radius_m

    # -- scene --------------------------------------------------------------------------------
    @property
    def focus_point(self) -> np.ndarray:
        """Where the eye looks: the centre of the target plane."""
        return self._plane_centre

    def build(self) -> mujoco.MjSpec:
        spec = mujoco.MjSpec()
        target = spec.worldbody.add_body(name="target", mocap=True, pos=self._plane_centre)
        target.add_geom(
            name="target",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[self.config.target_radius_m, 0, 0],
            rgba=[0.1, 0.8, 0.1, 1.0],
            group=TARGET_GEOM_GROUP,
            contype=0,
            conaffinity=0,
        )
        return spec

    def bind(self, model: mujoco.MjModel) -> None:
        self._mocap_id = int(model.body_mocapid[model.body(self.prefix + "target").id])
        self._geom_id = model.geom(self.prefix + "target").id

    # -- episode ------------------------------------------------------------------------------
    def reset(self, model: mujoco.MjModel, state: SimState, rng: np.random.Generator) -> None:
        self.paths = (SineMixture.sample(self.config, rng), SineMixture.sample(self.config, rng))
        self.time_s = 0.0
        model.geom_size[self._geom_id, 0] = self.config.target_radius_m
        self._move_target(state)

    def target_at(self, time_s: float) -> np.ndarray:
        """The target's centre (world, m) at ``time_s`` of this episode."""
        assert self.paths is not None, "reset the task first"
        lateral, vertical = self.paths
        c = self.config
        offset = np.array(
            [0.0, c.plane_width_m / 2 * lateral.value(time_s), c.plane_height_m / 2 * vertical.value(time_s)]
        )
        return self._plane_centre + offset

    def _move_target(self, state: SimState) -> None:
        assert self.paths is not None
        lateral, vertical = self.paths
        c = self.config
        self.target_position = self.target_at(self.time_s)
        self.target_velocity = np.array(
            [0.0, c.plane_width_m / 2 * lateral.rate(self.time_s), c.plane_height_m / 2 * vertical.rate(self.time_s)]
        )
        state.mocap_pos[self._mocap_id] = self.target_position

    def step(
        self, model: mujoco.MjModel, state: SimState, fingertip: np.ndarray, dt_s: float, rng: np.random.Generator
    ) -> TaskStep:
        self.time_s += dt_s
        self._move_target(state)
        offset = fingertip - self.target_position
        to_centre = math.sqrt(float(offset @ offset))
        distance = max(to_centre - self.config.target_radius_m, 0.0)
        events: dict[str, bool | int | float] = {
            "distance_to_target_m": distance,
            "distance_to_centre_m": to_centre,
            "inside_target": distance == 0.0,
        }
        truncated = self.time_s >= self.config.episode_s - 1e-9
        return TaskStep(reward_terms={"tracking": -distance}, events=events, truncated=truncated)

    # -- observation --------------------------------------------------------------------------
    def target_details(self) -> np.ndarray:
        return self.target_velocity

    def stateful_space(self) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, shape=(0,), dtype=np.float32)

    def stateful_observation(self) -> np.ndarray:
        return np.zeros(0, dtype=np.float32)
