"""Parking a remote-control car (paper §4.3.3): steer a toy car into a box with a gamepad's stick.

A gamepad lies in front of the user; its left thumb stick is a spring-centred hinge that the
fingertip tilts by pushing the knob (a real contact). A car runs along a straight track on a table
beyond it, and a parking box lies on the same track. Car and box start at independent, uniformly
drawn points of the track. The car obeys second-order dynamics,

    ẍ = max_acceleration · θ / θ_max − drag · ẋ

with θ the stick's tilt (forward positive) and x the car's position along the track (the user's
right positive). MuJoCo integrates them: the task sets the car motor's command from the tilt at
the end of each control step, so the command holds for the next step, as a radio link would.

Reward, eq. (8), with D(d) = exp(-distance_scale · d) − 1::

    r = D(|fingertip − knob|) + D(|car − box|) / 10
        + stick_bonus   once, when the fingertip first touches the knob
        + touch_reward_per_s · dt  while it touches the knob (ours, off by default)
        + car_approach_reward_per_m · (how much closer the car came this step)  (ours, off by default)
        + parked_bonus  while the car is inside the box and slower than parked_speed_m_per_s

With ``push_side_offset_m`` (ours, 0 by default) the fingertip term's knob point moves behind the knob while
the car has to go right and in front of it while it has to go left: the side a push there tilts the right way.
The environment subtracts the effort cost. Episodes last ``episode_s`` and end by truncation;
the task has no stateful information.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from gymnasium import spaces

from sim.assets import car_track, gamepad
from sim.body import BodyLandmarks
from sim.bounds import bounded, check_bounds
from sim.physics import SimState
from sim.tasks.base import TaskStep


@dataclass(frozen=True)
class RemoteDrivingConfig:
    """Remote-driving parameters; reward and episode defaults are the paper's (§4.3.3), the device's
    dimensions and dynamics are this implementation's choice. Placement, dimensions and the
    stick's and car's mechanics (stiffness, damping, mass, drag) are fixed when the scene is built;
    the acceleration gain, parking speed, reward and episode length may change between episodes
    (a curriculum)."""

    stick_offset_forward_m: float = bounded(0.40, at_least=-2, at_most=2)
    """Position of the stick's pivot relative to the shoulder: forward..."""
    stick_offset_right_m: float = bounded(0.10, at_least=-2, at_most=2)
    """...to the right..."""
    stick_offset_up_m: float = bounded(-0.30, at_least=-2, at_most=2)
    """...and up (negative: below the shoulder)."""
    stick_cap: str = "ball"
    """The knob's cap: ``"ball"`` (pushed from the side), or ``"cup"``, a shallow cup with a raised rim, as real
    thumb sticks have, that a fingertip resting in it tilts either way by moving forward or back. The task's knob
    point (the fingertip term's aim, the target the user perceives) is the ball's centre or the cup's floor."""
    stick_max_tilt_rad: float = bounded(0.35, above=0, at_most=1.5)
    """The stick tilts this far either way (20°); at most 1.5 rad (86°)."""
    stick_stiffness_nm_per_rad: float = bounded(0.05, above=0, at_most=100)
    """Centring spring: full tilt takes about 0.6 N on the knob."""
    stick_damping_nms_per_rad: float = bounded(5e-4, at_least=0, at_most=100)
    stick_armature_kgm2: float = bounded(2e-5, at_least=0, at_most=1)
    """Added rotor inertia; keeps the light stick's spring stable at the 2 ms physics step."""
    track_offset_forward_m: float = bounded(0.85, at_least=-2, at_most=2)
    """Position of the track's centre relative to the shoulder: forward..."""
    track_offset_right_m: float = bounded(0.10, at_least=-2, at_most=2)
    """...to the right..."""
    track_offset_up_m: float = bounded(-0.35, at_least=-2, at_most=2)
    """...and up."""
    track_length_m: float = bounded(1.0, above=0, at_most=10)
    target_length_m: float = bounded(0.30, above=0, at_most=10)
    """Length of the parking box along the track; the car is inside while its centre is."""
    car_mass_kg: float = bounded(0.2, above=0, at_most=1000)
    max_acceleration_m_per_s2: float = bounded(1.0, at_least=0, at_most=100)
    """The car's acceleration at full tilt."""
    drag_per_s: float = bounded(1.0, at_least=0, at_most=100)
    """Speed-proportional deceleration; top speed is max_acceleration / drag."""
    parked_speed_m_per_s: float = bounded(0.1, at_least=0, at_most=10)
    """The car counts as parked inside the box below this speed."""
    distance_scale: float = bounded(3.0, above=0, at_most=1000)
    """Steepness of D (the 3 in eq. 8)."""
    car_distance_weight: float = bounded(0.1, at_least=0, at_most=100)
    """Weight of the car-to-box term (the 1/10 in eq. 8)."""
    stick_bonus: float = bounded(0.8, at_least=0, at_most=1000)
    touch_reward_per_s: float = bounded(0.0, at_least=0, at_most=1000)
    """Reward for each second the fingertip touches the knob (0: the paper's; only the first touch pays). The
    shipped user hovers a few centimetres short of the knob in half the episodes it loses: eq. 8 pays little
    for the last centimetres, and the one-off bonus pays nothing for staying on the stick."""
    push_side_offset_m: float = bounded(0.0, at_least=0, at_most=0.1)
    """When above 0, eq. 8's fingertip term measures the distance to a point this far behind the knob's centre
    while the car has to go right (a forward push) and this far in front of it while the car has to go left (0:
    the knob's centre, the paper's). The shipped user reaches every knob from the front, 1.4-2.6 cm ahead of its
    centre, so it can only pull the stick back, and it loses every car that has to go right."""
    car_approach_reward_per_m: float = bounded(0.0, at_least=0, at_most=1000)
    """Reward for each metre the car comes closer to the box in a step, the same taken for each metre it goes
    away (0: the paper's). Eq. 8's car term is a tenth of the fingertip's and barely changes between two steps,
    so it hardly tells a tilt the right way from the wrong one; this term does."""
    parked_bonus: float = bounded(8.0, at_least=0, at_most=1000)
    episode_s: float = bounded(10.0, above=0, at_most=600)
    car_min_start_distance_m: float = bounded(0.0, at_least=0, at_most=10)
    """The car starts at least this far from the box's centre (the paper: 0, anywhere). Above half
    the box's length the car never starts parked, which a training curriculum uses at first:
    otherwise a user learns early on that touching the stick loses the bonus it was given."""
    car_start_left_probability: float | None = bounded(None, at_least=0, at_most=1)
    """The chance that the car starts on the box's left (None: the paper's, uniformly along the track, so each
    side as often as it is long). A side with no room for the car gives way to the other. Driving right and
    driving left are different pushes on the knob, and a user may know only one of them."""

    def __post_init__(self) -> None:
        check_bounds(self)
        if self.stick_cap not in gamepad.CAPS:
            raise ValueError(f"unknown stick_cap {self.stick_cap!r}; valid: {', '.join(map(repr, gamepad.CAPS))}")
        if self.target_length_m >= self.track_length_m:
            raise ValueError("target_length_m must be shorter than track_length_m")
        if self.track_length_m <= 2 * car_track.CAR_SIZE_M[1]:
            raise ValueError("the track must be longer than the car")
        travel = car_track.car_travel_m(self.track_length_m)
        if not 0 <= self.car_min_start_distance_m < travel:
            raise ValueError(f"car_min_start_distance_m must lie in [0, {travel:.3f}) (the car's travel either way)")


def distance_reward(distance_m: float, distance_scale: float) -> float:
    """D of eq. (8): 0 at distance 0, approaching -1 far away."""
    return math.exp(-distance_scale * distance_m) - 1.0


def car_acceleration(tilt_rad: float, config: RemoteDrivingConfig) -> float:
    """The acceleration the stick commands (m/s², the user's right positive)."""
    tilt = min(max(tilt_rad / config.stick_max_tilt_rad, -1.0), 1.0)
    return config.max_acceleration_m_per_s2 * tilt


def car_start(box_m: float, config: RemoteDrivingConfig, rng: np.random.Generator) -> float:
    """A car position at least ``car_min_start_distance_m`` from the box's centre ``box_m``: drawn uniformly
    from the track's points, or first a side with ``car_start_left_probability`` and then uniformly on it."""
    travel, gap = car_track.car_travel_m(config.track_length_m), config.car_min_start_distance_m
    left = max(0.0, (box_m - gap) + travel)  # length of [-travel, box - gap]
    right = max(0.0, travel - (box_m + gap))  # length of [box + gap, travel]
    p_left = config.car_start_left_probability
    if p_left is None or left == 0.0 or right == 0.0:
        u = float(rng.uniform(0.0, left + right))
    else:
        u = float(rng.uniform(0.0, left)) if rng.random() < p_left else left + float(rng.uniform(0.0, right))
    return -travel + u if u < left else box_m + gap + (u - left)


class RemoteDrivingTask:
    prefix = "remote_driving/"
    needs_contacts = True
    #: The car's position relative to the box's centre and its velocity (m, m/s, along the track)
    #: follow the knob in the target perception.
    target_details_size = 2

    def __init__(self, config: RemoteDrivingConfig, landmarks: BodyLandmarks):
        self.config = config
        c = config
        # The body faces +x with +y to its left, so "right" is -y.
        self._pivot = landmarks.shoulder + np.array(
            [c.stick_offset_forward_m, -c.stick_offset_right_m, c.stick_offset_up_m]
        )
        self._track_centre = landmarks.shoulder + np.array(
            [c.track_offset_forward_m, -c.track_offset_right_m, c.track_offset_up_m]
        )
        self.target_position = self._pivot + np.array([0.0, 0.0, gamepad.knob_height_m(c.stick_cap)])
        self.target_radius_m = gamepad.KNOB_RADIUS_M
        self.box_position_m = 0.0
        """Centre of the parking box along the track (the user's right positive)."""
        self.car_position_m = 0.0
        self.car_velocity_m_per_s = 0.0
        self.stick_tilt_rad = 0.0
        self.touched_stick = False
        self._car_distance_m = abs(self.car_position_m - self.box_position_m)
        self._time_s = 0.0
        self._ids: dict[str, int] = {}

    # -- scene --------------------------------------------------------------------------------
    @property
    def focus_point(self) -> np.ndarray:
        """Where the eye looks: between the gamepad and the track."""
        return (self._pivot + self._track_centre) / 2

    def build(self) -> mujoco.MjSpec:
        c = self.config
        spec = mujoco.MjSpec()
        pad = gamepad.get_spec(
            c.stick_max_tilt_rad,
            c.stick_stiffness_nm_per_rad,
            c.stick_damping_nms_per_rad,
            c.stick_armature_kgm2,
            c.stick_cap,
        )
        spec.attach(pad, prefix="gamepad/", frame=spec.worldbody.add_frame(pos=self._pivot))
        track = car_track.get_spec(c.track_length_m, c.target_length_m, c.car_mass_kg, c.drag_per_s)
        spec.attach(track, prefix="track/", frame=spec.worldbody.add_frame(pos=self._track_centre))
        return spec

    def bind(self, model: mujoco.MjModel) -> None:
        p = self.prefix
        stick, car = model.joint(p + "gamepad/tilt"), model.joint(p + "track/drive")
        self._ids = {
            "stick_qpos": int(stick.qposadr[0]),
            "stick_dof": int(stick.dofadr[0]),
            "car_qpos": int(car.qposadr[0]),
            "car_dof": int(car.dofadr[0]),
            "car_motor": model.actuator(p + "track/drive").id,
            "knob_touch": int(model.sensor(p + "gamepad/knob_touch").adr[0]),
            "knob_site": model.site(p + "gamepad/knob_touch").id,
            "box_mocap": int(model.body_mocapid[model.body(p + "track/target").id]),
        }

    def track_point(self, position_m: float) -> np.ndarray:
        """The world point at ``position_m`` along the track (on the table's top)."""
        return self._track_centre + np.array([0.0, -position_m, 0.0])

    # -- episode ------------------------------------------------------------------------------
    def reset(self, model: mujoco.MjModel, state: SimState, rng: np.random.Generator) -> None:
        c, ids = self.config, self._ids
        box_travel = (c.track_length_m - c.target_length_m) / 2
        self.box_position_m = float(rng.uniform(-box_travel, box_travel))
        self.car_position_m = car_start(self.box_position_m, c, rng)
        state.qpos[ids["car_qpos"]] = self.car_position_m
        state.qpos[ids["stick_qpos"]] = 0.0
        state.ctrl[ids["car_motor"]] = 0.0
        state.mocap_pos[ids["box_mocap"]] = self.track_point(self.box_position_m)
        self.car_velocity_m_per_s = 0.0
        self.stick_tilt_rad = 0.0
        self.target_position = self._pivot + np.array([0.0, 0.0, gamepad.knob_height_m(c.stick_cap)])
        self.touched_stick = False
        self._car_distance_m = abs(self.car_position_m - self.box_position_m)
        self._time_s = 0.0

    def read(self, state: SimState) -> tuple[float, float, float, np.ndarray]:
        """Stick tilt (rad), car position (m) and velocity (m/s) and the knob's position, as the physics holds them."""
        ids = self._ids
        return (float(state.qpos[ids["stick_qpos"]]), float(state.qpos[ids["car_qpos"]]),
                float(state.qvel[ids["car_dof"]]), state.site_xpos[ids["knob_site"]].copy())  # fmt: skip

    def step(
        self, model: mujoco.MjModel, state: SimState, fingertip: np.ndarray, dt_s: float, rng: np.random.Generator
    ) -> TaskStep:
        c, ids = self.config, self._ids
        self._time_s += dt_s
        self.stick_tilt_rad, self.car_position_m, self.car_velocity_m_per_s, self.target_position = self.read(state)
        state.ctrl[ids["car_motor"]] = car_acceleration(self.stick_tilt_rad, c)

        touching = bool(state.sensordata[ids["knob_touch"]] > 0.0)
        first_touch = touching and not self.touched_stick
        self.touched_stick = self.touched_stick or touching
        offset = fingertip - self.target_position
        finger_distance = math.sqrt(float(offset @ offset))
        car_distance = abs(self.car_position_m - self.box_position_m)
        inside = car_distance <= c.target_length_m / 2
        push_distance = finger_distance
        if c.push_side_offset_m and not inside:
            # Forward (+x) tilt drives the car right (towards larger positions): push from behind to go right.
            way = math.copysign(c.push_side_offset_m, self.box_position_m - self.car_position_m)
            push_distance = math.dist(fingertip, self.target_position - np.array([way, 0.0, 0.0]))
        parked = inside and abs(self.car_velocity_m_per_s) < c.parked_speed_m_per_s
        truncated = self._time_s >= c.episode_s - 1e-9
        reward_terms = {
            "fingertip_stick": distance_reward(push_distance, c.distance_scale),
            "car_target": c.car_distance_weight * distance_reward(car_distance, c.distance_scale),
            "stick_bonus": c.stick_bonus if first_touch else 0.0,
            "stick_touch": c.touch_reward_per_s * dt_s if touching else 0.0,
            "car_approach": c.car_approach_reward_per_m * (self._car_distance_m - car_distance),
            "parked_bonus": c.parked_bonus if parked else 0.0,
        }
        self._car_distance_m = car_distance
        events: dict[str, bool | int | float] = {
            "fingertip_stick_distance_m": finger_distance,
            "car_target_distance_m": car_distance,
            "touching_stick": touching,
            "first_touch": first_touch,
            "parked": parked,
            # One trial per episode for the training log: parked when time runs out, or not.
            "hit": truncated and parked,
            "timeout": truncated and not parked,
        }
        return TaskStep(reward_terms=reward_terms, events=events, truncated=truncated)

    # -- observation --------------------------------------------------------------------------
    def target_details(self) -> np.ndarray:
        return np.array([self.car_position_m - self.box_position_m, self.car_velocity_m_per_s])

    def stateful_space(self) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, shape=(0,), dtype=np.float32)

    def stateful_observation(self) -> np.ndarray:
        return np.zeros(0, dtype=np.float32)
