"""Mid-air pointing (paper §4.2): hold the fingertip inside spherical targets on a plane.

Reward, eq. (4), with d the distance from the fingertip to the target's surface::

    r = hit_bonus                                   when the dwell time is reached (a hit)
        0                                           while the fingertip is inside the target
        (exp(-distance_scale * d) - 1) / distance_scale   otherwise

Our additions, off by default (the paper's reward): a near-field term ``precision_weight * (exp(-e /
precision_scale_m) - 1)``, with e the distance to the surface outside the target (``precision_from =
"surface"``) or to the centre everywhere, inside too (``"centre"``); and ``dwell_reward_per_s`` for each
second inside the target. Eq. 4 is flat at the surface and inside, so a hand that hovers at the edge of a
1 cm target earns as much as one inside it; the centre-based term and the dwell reward tell them apart.

The environment subtracts the effort cost. Stateful information: targets left in the episode
and time spent inside the current target, both scaled to [-1, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np
from gymnasium import spaces

from sim.body import BodyLandmarks
from sim.bounds import bounded, check_bounds
from sim.physics import SimState
from sim.tasks.base import TaskStep

TARGET_GEOM_GROUP = 2
"""Geom group of task objects; the eye camera draws it."""
BACKDROP_HALF_THICKNESS_M = 0.01
#: Where the backdrop waits while no target is shown on it: far below the scene, beyond every camera's far plane.
BACKDROP_HIDDEN = (0.0, 0.0, -100.0)
BACKDROP_GREY = (0.85, 0.85, 0.88, 1.0)
#: With ``backdrop_random_grey``: the range of a panel's grey level and the most each channel departs from it.
BACKDROP_GREY_LEVELS, BACKDROP_TINT = (0.05, 0.95), 0.05
DEVICE_PREFIX = "device/"
"""Prefix of the device's names inside the task (so ``pointing/device/<name>`` in the scene)."""
TARGET_SITE_PREFIX = "target"
"""Sites whose names start with this are a device's targets unless ``target_sites`` names them."""
REACH_TRIES = 100
"""Draws of a random target's position before one out of reach is brought within ``max_reach_m``."""


@dataclass(frozen=True)
class SiteTarget:
    name: str
    position: np.ndarray
    radius_m: float


@dataclass(frozen=True)
class PointingConfig:
    """Pointing task parameters; defaults are the paper's (§4.2)."""

    variant: Literal["random", "iso", "device"] = "random"
    """``random``: targets anywhere on the plane; ``iso``: ISO 9241-9 circle, for evaluation;
    ``device``: the device's target sites, one at random per trial."""
    plane_offset_forward_m: float = bounded(0.55, at_least=-2, at_most=2)
    """Distance of the target plane's centre in front of the shoulder."""
    plane_offset_right_m: float = bounded(0.10, at_least=-2, at_most=2)
    """Distance of the target plane's centre to the right of the shoulder."""
    plane_offset_up_m: float = bounded(0.0, at_least=-2, at_most=2)
    """Height of the target plane's centre above the shoulder (0: the paper's, at shoulder height). A training
    volume may be shifted down to give the region below the shoulder, where desk panels sit, more targets."""
    plane_width_m: float = bounded(0.60, at_least=0, at_most=2)
    plane_height_m: float = bounded(0.60, at_least=0, at_most=2)
    plane_depth_m: float = bounded(0.0, at_least=0, at_most=2)
    """Targets lie up to half this in front of or behind the plane (0: on it, the paper's task). A
    training curriculum uses it so that the user learns to bend its elbow: on the paper's plane,
    most targets are within reach of the straight arm."""
    focus_share: float = bounded(0.0, at_least=0, at_most=1)
    """The share of random targets drawn in a second, smaller box (``focus_centre_m``, ``focus_size_m``) instead
    of the plane's volume: a training config may give a region its user misses (a desk panel's keys nearest the
    body and lowest) many more targets without dropping the rest of the volume (0: none, the paper's)."""
    focus_centre_m: tuple[float, float, float] = bounded((0.375, -0.15, -0.27), at_least=-2, at_most=2)
    """The focus box's centre relative to the right shoulder: forward, left, up (as ``device_position_m``)."""
    focus_size_m: tuple[float, float, float] = bounded((0.05, 0.20, 0.06), at_least=0, at_most=2)
    """The focus box's depth, width and height; its targets lie anywhere inside it."""
    backdrop_share: float = bounded(0.0, at_least=0, at_most=1)
    """The share of random targets shown on a panel, as a device's keys sit on its plate: a grey box 2 cm thick
    whose face lies just behind the target, 16-40 cm square, turned up to ``backdrop_tilt_deg`` about the
    vertical and the lateral axis, the target anywhere on it (0: none, the paper's empty background). A user
    that sees learns on it that the target is not the largest near surface in view. The arm passes through it."""
    backdrop_tilt_deg: float = bounded(45.0, at_least=0, at_most=90)
    """The most a backdrop panel turns about the vertical and about the lateral axis, each drawn uniformly."""
    backdrop_random_grey: bool = False
    """Each backdrop panel a grey of its own, from a dark screen's (0.05) to a light plate's (0.95), each channel
    tinted by up to 0.05, so that a user that sees learns the target's colour apart from any plate's rather than
    from one grey (False: every panel the light grey 0.85, 0.85, 0.88)."""
    max_reach_m: float = bounded(0.0, at_least=0, at_most=3)
    """Random targets whose centre lies farther than this from the shoulder are drawn again (0: no limit, the
    paper's). The straight arm reaches about 0.72 m forward, and the far corners of a 30 cm deep volume with
    the paper's plane lie 0.8 m away: a 1 cm target there is out of reach, a 10 cm one only at its edge."""
    target_radius_min_m: float = bounded(0.05, above=0, at_most=0.5)
    target_radius_max_m: float = bounded(0.15, above=0, at_most=0.5)
    target_radius_distribution: Literal["uniform", "log_uniform"] = "uniform"
    """How random target radii are drawn between min and max: ``uniform`` (the paper's), or
    ``log_uniform``, as many 1-2 cm targets as 7-15 cm ones (real interfaces' keys and buttons are
    small; Fitts' index of difficulty grows with the log of the width)."""
    dwell_time_s: float = bounded(0.5, above=0, at_most=10)
    """Time the fingertip must stay inside a target to hit it."""
    trial_timeout_s: float = bounded(4.0, above=0, at_most=60)
    """A new target appears after this long without a hit."""
    min_target_distance_m: float = bounded(0.30, at_least=0, at_most=3)
    """Rejection sampling keeps consecutive targets at least this far apart..."""
    max_sampling_tries: int = bounded(10, at_least=1, at_most=1000)
    """...but gives up after this many tries."""
    targets_per_episode: int = bounded(14, at_least=1, at_most=1000)
    hit_bonus: float = bounded(8.0, at_least=0, at_most=1000)
    distance_scale: float = bounded(10.0, above=0, at_most=1000)
    """Steepness of the shaped reward outside the target (the 10 in eq. 4)."""
    precision_weight: float = bounded(0.0, at_least=0, at_most=10)
    """Weight of a near-field term added outside the target, ``precision_weight * (exp(-d /
    precision_scale_m) - 1)`` with d the distance to its surface: eq. 4 alone changes by about 0.01 a
    step over the last centimetre, too little to guide the hand onto a 1 cm target (0: the paper's)."""
    precision_scale_m: float = bounded(0.02, above=0, at_most=1)
    """The near-field term's length scale."""
    precision_from: Literal["surface", "centre"] = "surface"
    """What the near-field term measures: the distance to the target's surface, outside it only
    (``surface``), or to its centre, inside the target too (``centre``), so that it keeps pulling the
    fingertip away from the edge, where the slightest tremor ends the dwell."""
    dwell_reward_per_s: float = bounded(0.0, at_least=0, at_most=1000)
    """Reward for each second the fingertip spends inside the target (0: the paper's; only the hit
    pays)."""
    iso_target_count: int = bounded(13, at_least=2, at_most=100)
    """Targets on the ISO circle, visited in the order 0, k, 2k, ... with k = ceil(n / 2)."""
    iso_target_radius_m: float = bounded(0.05, above=0, at_most=0.5)
    iso_circle_radius_m: float = bounded(0.15, above=0, at_most=1)
    """Radius of the ISO circle, centred on the target plane."""
    device_path: str = ""
    """An uploaded device (an MJCF ``.xml`` or a ``.zip`` bundle) placed in the scene; empty: none.
    The eye sees it; the arm passes through it (mid-air pointing has no contacts)."""
    device_position_m: tuple[float, float, float] = bounded((0.55, -0.10, 0.0), at_least=-2, at_most=2)
    """Where the device's origin sits relative to the right shoulder: forward, left, up; each within 2 m."""
    device_euler_deg: tuple[float, float, float] = bounded((0.0, 0.0, 0.0), at_least=-360, at_most=360)
    """The device's orientation as MJCF euler angles (x, y, z, rotating axes), in degrees."""
    target_sites: tuple[str, ...] = ()
    """With ``variant = "device"``: the names of the device's sites that are targets (a target's
    radius is its site's size); empty: every site whose name starts with ``target``."""

    def __post_init__(self) -> None:
        # TOML and JSON give lists; the config must stay hashable (compiled scenes are cached by it).
        for name in ("device_position_m", "device_euler_deg", "target_sites", "focus_centre_m", "focus_size_m"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        check_bounds(self)
        if self.variant not in ("random", "iso", "device"):
            raise ValueError(f"unknown pointing variant {self.variant!r}; valid: 'random', 'iso', 'device'")
        if self.precision_from not in ("surface", "centre"):
            raise ValueError(f"unknown precision_from {self.precision_from!r}; valid: 'surface', 'centre'")
        if self.target_radius_distribution not in ("uniform", "log_uniform"):
            raise ValueError(
                f"unknown target_radius_distribution {self.target_radius_distribution!r}; "
                "valid: 'uniform', 'log_uniform'"
            )
        if self.variant == "device" and not self.device_path:
            raise ValueError("variant 'device' takes its targets from a device: set device_path")
        for name in ("device_position_m", "device_euler_deg", "focus_centre_m", "focus_size_m"):
            if len(getattr(self, name)) != 3:
                raise ValueError(f"{name} takes three numbers, got {len(getattr(self, name))}")
        if self.target_radius_min_m > self.target_radius_max_m:
            raise ValueError("target_radius_min_m must not exceed target_radius_max_m")


def shaped_reward(distance_to_surface_m: float, distance_scale: float) -> float:
    """The 'otherwise' branch of eq. (4): negative, approaching 0 at the target's surface."""
    return (math.exp(-distance_to_surface_m * distance_scale) - 1.0) / distance_scale


def _sample_radius(config: PointingConfig, rng: np.random.Generator) -> float:
    low, high = config.target_radius_min_m, config.target_radius_max_m
    if config.target_radius_distribution == "log_uniform":
        return float(math.exp(rng.uniform(math.log(low), math.log(high))))
    return float(rng.uniform(low, high))


def device_targets(model: mujoco.MjModel, prefix: str, names: tuple[str, ...]) -> list[SiteTarget]:
    """The device's target sites (``names``, or every ``target*`` site) at the model's initial pose."""
    sites = {
        model.site(i).name.removeprefix(prefix): i for i in range(model.nsite) if model.site(i).name.startswith(prefix)
    }
    if names:
        missing = [name for name in names if name not in sites]
        if missing:
            raise ValueError(
                f"the device has no site {', '.join(map(repr, missing))}; its sites: {', '.join(sites) or 'none'}"
            )
        chosen = list(names)
    else:
        chosen = [name for name in sites if name.startswith(TARGET_SITE_PREFIX)]
        if not chosen:
            raise ValueError(
                f"the device has no site named {TARGET_SITE_PREFIX}*; name its targets so or list them in "
                f"target_sites (its sites: {', '.join(sites) or 'none'})"
            )
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    return [
        SiteTarget(name, data.site_xpos[sites[name]].copy(), float(model.site_size[sites[name], 0])) for name in chosen
    ]


def iso_order(count: int) -> list[int]:
    """Circle indices in ISO 9241-9 order: each target lies across the circle from the last."""
    step = math.ceil(count / 2)
    return [(i * step) % count for i in range(count)]


class PointingTask:
    prefix = "pointing/"
    needs_contacts = False

    def __init__(self, config: PointingConfig, landmarks: BodyLandmarks):
        self.config = config
        self._shoulder = landmarks.shoulder
        self.target_position = self._plane_centre.copy()
        self.target_radius_m = config.target_radius_max_m
        self._mocap_id = -1
        self._iso_start = 0
        self._geom_id = -1
        self._backdrop_id = -1
        self._targets_done = 0
        self._inside_s = 0.0
        self._trial_s = 0.0
        self.site_targets: list[SiteTarget] = []
        self.target_name = ""

    @property
    def _plane_centre(self) -> np.ndarray:
        """The target plane's centre, from the config (a curriculum may move it between episodes)."""
        c = self.config
        # The body faces +x with +y to its left, so "right" is -y.
        return self._shoulder + np.array([c.plane_offset_forward_m, -c.plane_offset_right_m, c.plane_offset_up_m])

    # -- scene --------------------------------------------------------------------------------
    @property
    def focus_point(self) -> np.ndarray:
        """Where the eye looks: the centre of the target plane."""
        return self._plane_centre

    def build(self) -> mujoco.MjSpec:
        c = self.config
        spec = mujoco.MjSpec()
        target = spec.worldbody.add_body(name="target", mocap=True, pos=self._plane_centre)
        target.add_geom(
            name="target",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[c.target_radius_max_m, 0, 0],
            rgba=[0.1, 0.8, 0.1, 1.0],
            group=TARGET_GEOM_GROUP,
            contype=0,
            conaffinity=0,
        )
        if c.backdrop_share:
            spec.worldbody.add_geom(
                name="backdrop",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[BACKDROP_HALF_THICKNESS_M, 0.1, 0.1],
                # Built where the targets are: the scene's extent, and with it the eye's depth range, stays as
                # without it. The task hides it at run time.
                pos=self._plane_centre + np.array([0.1, 0.0, 0.0]),
                rgba=list(BACKDROP_GREY),
                group=TARGET_GEOM_GROUP,
                contype=0,
                conaffinity=0,
            )
        if c.device_path:
            self._attach_device(spec)
        return spec

    def _attach_device(self, spec: mujoco.MjSpec) -> None:
        from sim.devices.placement import attach_device  # only device scenes pay for the bundle checks

        c = self.config
        origin = self._shoulder + np.array(c.device_position_m)
        attach_device(spec, Path(c.device_path), origin, c.device_euler_deg, DEVICE_PREFIX)

    def bind(self, model: mujoco.MjModel) -> None:
        body_id = model.body(self.prefix + "target").id
        self._mocap_id = int(model.body_mocapid[body_id])
        self._geom_id = model.geom(self.prefix + "target").id
        self._backdrop_id = model.geom(self.prefix + "backdrop").id if self.config.backdrop_share else -1
        if self.config.variant == "device":
            self.site_targets = device_targets(model, self.prefix + DEVICE_PREFIX, self.config.target_sites)

    # -- episode ------------------------------------------------------------------------------
    def reset(self, model: mujoco.MjModel, state: SimState, rng: np.random.Generator) -> None:
        self._targets_done = 0
        self._iso_start = int(rng.integers(self.config.iso_target_count))
        self._spawn(model, state, rng, previous=None)

    def _spawn(
        self, model: mujoco.MjModel, state: SimState, rng: np.random.Generator, previous: np.ndarray | None
    ) -> None:
        c = self.config
        if c.variant == "iso":
            order = iso_order(c.iso_target_count)
            index = order[(self._targets_done + self._iso_start) % c.iso_target_count]
            angle = 2 * math.pi * index / c.iso_target_count
            offset = c.iso_circle_radius_m * np.array([0.0, math.cos(angle), math.sin(angle)])
            position, radius = self._plane_centre + offset, c.iso_target_radius_m
        elif c.variant == "device":
            choices = [t for t in self.site_targets if t.name != self.target_name] or self.site_targets
            site = choices[int(rng.integers(len(choices)))]
            position, radius, self.target_name = site.position.copy(), site.radius_m, site.name
        else:
            position = self._sample_position(rng)
            for _ in range(c.max_sampling_tries - 1):
                if previous is None or np.linalg.norm(position - previous) >= c.min_target_distance_m:
                    break
                position = self._sample_position(rng)
            radius = _sample_radius(c, rng)
        self.target_position = position
        self.target_radius_m = radius
        state.mocap_pos[self._mocap_id] = position
        model.geom_size[self._geom_id, 0] = radius
        if self._backdrop_id >= 0:
            self._place_backdrop(model, rng, position, radius)
        self._inside_s = 0.0
        self._trial_s = 0.0

    def _place_backdrop(
        self, model: mujoco.MjModel, rng: np.random.Generator, target: np.ndarray, radius: float
    ) -> None:
        """Behind the new target with ``backdrop_share``'s probability (random targets only), else out of sight."""
        c, geom = self.config, self._backdrop_id
        if c.variant != "random" or rng.random() >= c.backdrop_share:
            model.geom_pos[geom] = BACKDROP_HIDDEN
            return
        half = rng.uniform(0.08, 0.20, size=2)
        yaw, pitch = np.deg2rad(rng.uniform(-c.backdrop_tilt_deg, c.backdrop_tilt_deg, size=2))
        quat = np.zeros(4)
        mujoco.mju_euler2Quat(quat, [0.0, pitch, yaw], "xyz")
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, quat)
        axes = rotation.reshape(3, 3)  # columns: the panel's normal (its -x face looks at the user), width, height
        # The face 2 mm behind the target's centre, as a keypad's key sites sit; the target anywhere on the face.
        along = rng.uniform(-1.0, 1.0, size=2) * np.maximum(half - radius, 0.0)
        centre = (
            target + axes[:, 0] * (0.002 + BACKDROP_HALF_THICKNESS_M) - axes[:, 1] * along[0] - axes[:, 2] * along[1]
        )
        model.geom_pos[geom] = centre
        model.geom_quat[geom] = quat
        model.geom_size[geom] = [BACKDROP_HALF_THICKNESS_M, half[0], half[1]]
        if c.backdrop_random_grey:
            grey = rng.uniform(*BACKDROP_GREY_LEVELS) + rng.uniform(-BACKDROP_TINT, BACKDROP_TINT, size=3)
            model.geom_rgba[geom, :3] = np.clip(grey, 0.0, 1.0)

    def _sample_position(self, rng: np.random.Generator) -> np.ndarray:
        c = self.config
        for _ in range(REACH_TRIES):
            if c.focus_share and rng.random() < c.focus_share:
                position = self._shoulder + np.array(c.focus_centre_m) + rng.uniform(-0.5, 0.5, 3) * c.focus_size_m
            else:
                lateral = rng.uniform(-c.plane_width_m / 2, c.plane_width_m / 2)
                vertical = rng.uniform(-c.plane_height_m / 2, c.plane_height_m / 2)
                forward = rng.uniform(-c.plane_depth_m / 2, c.plane_depth_m / 2) if c.plane_depth_m else 0.0
                position = self._plane_centre + np.array([forward, lateral, vertical])
            reach = float(np.linalg.norm(position - self._shoulder))
            if not c.max_reach_m or reach <= c.max_reach_m:
                return position
        # A volume almost wholly out of reach: bring the last draw in along its line to the shoulder.
        return self._shoulder + (position - self._shoulder) * (c.max_reach_m / reach)

    def step(
        self, model: mujoco.MjModel, state: SimState, fingertip: np.ndarray, dt_s: float, rng: np.random.Generator
    ) -> TaskStep:
        c = self.config
        offset = fingertip - self.target_position
        distance = math.sqrt(float(offset @ offset)) - self.target_radius_m
        inside = distance <= 0.0
        self._inside_s = self._inside_s + dt_s if inside else 0.0
        self._trial_s += dt_s
        hit = self._inside_s >= c.dwell_time_s - 1e-9
        timeout = not hit and self._trial_s >= c.trial_timeout_s - 1e-9
        if hit:
            reward = c.hit_bonus
        elif inside:
            reward = c.dwell_reward_per_s * dt_s
        else:
            reward = shaped_reward(distance, c.distance_scale)
        if not hit and c.precision_weight and (c.precision_from == "centre" or not inside):
            error = distance + self.target_radius_m if c.precision_from == "centre" else distance
            reward += c.precision_weight * (math.exp(-error / c.precision_scale_m) - 1.0)
        events: dict[str, bool | int | float] = {
            "target_index": self._targets_done,
            "distance_to_target_m": max(distance, 0.0),
            "inside_target": inside,
            "hit": hit,
            "timeout": timeout,
            "new_target": False,
        }
        terminated = False
        if hit or timeout:
            self._targets_done += 1
            terminated = self._targets_done >= c.targets_per_episode
            if not terminated:
                self._spawn(model, state, rng, previous=self.target_position)
                events["new_target"] = True
        return TaskStep(reward_terms={"pointing": reward}, events=events, terminated=terminated)

    # -- stateful information -----------------------------------------------------------------
    def stateful_space(self) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

    def stateful_observation(self) -> np.ndarray:
        c = self.config
        targets_left = (c.targets_per_episode - self._targets_done) / c.targets_per_episode
        dwell = min(self._inside_s / c.dwell_time_s, 1.0)
        return np.array([2 * targets_left - 1, 2 * dwell - 1], dtype=np.float32)
