"""Operating a designer's device: press its buttons, set its sliders and knobs, tilt its sticks.

The device is an upload (``device_path``) whose interactive elements are found by their names
(:mod:`sim.devices.elements`); its collision geoms touch the fingertip (:func:`sim.devices.placement.attach_device`).
At build time every element's moving body gets a touch zone (a box site around its geoms, with a touch sensor),
so that a press is the force of a real contact against the element's spring and the element's handle can be
followed as it moves.

Goals (``goal``), a trial each:

- ``press_sequence``: press the buttons of ``sequence`` in order, or of random sequences of ``sequence_length``
  buttons (4-digit codes on a keypad); every press is a trial, a wrong button ends it as an error.
- ``choice_reaction``: a display shows the colour of one button (its cap's own colour unless
  ``stimulus_colours`` maps them); press that button.
- ``set_value``: bring a slider, knob or switch to a value (a fraction of its range) and hold it there.
- ``hold_stick``: tilt a stick in a direction and hold it.

A button is pressed when its travel reaches ``press_travel_fraction`` of its range (``press_detection =
"travel"``) or the fingertip pushes its touch zone with ``press_force_n`` (``"force"``); it must come back
below ``release_fraction`` of that before it can be pressed again. Pressing any button ends a press trial,
as does ``trial_timeout_s`` without one.

Reward, the paper's structure (eq. 7 for presses): with d the distance from the fingertip to the element to
operate (a button's resting face, another element's handle)::

    r = hit_bonus                                          on success
        (exp(-distance_scale * d) - 1) / distance_scale    otherwise
        - wrong_press_penalty                              on a press of the wrong button (ours, 0 by default)
        - value_weight * |value error|                     for set_value and hold_stick, besides

The environment subtracts the effort cost. Stateful information: the trials left in the episode, scaled to
[-1, 1] (as choice reaction's, so that its users start here unchanged).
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
from sim.devices.elements import Element, find_elements
from sim.physics import SimState
from sim.tasks.base import TaskStep
from sim.tasks.pointing.task import shaped_reward

DEVICE_PREFIX = "device/"
"""Prefix of the device's names inside the task (so ``device/device/<name>`` in the scene)."""
ZONE_SUFFIX = "__zone"
"""Name of the touch-zone site and sensor added to each element: ``<element>__zone``."""
ZONE_MARGIN_M = 0.004
"""The touch zone reaches this far beyond the element's geoms."""
Goal = Literal["press_sequence", "choice_reaction", "set_value", "hold_stick"]
GOALS: tuple[Goal, ...] = ("press_sequence", "choice_reaction", "set_value", "hold_stick")
#: Element kinds each goal operates.
GOAL_KINDS = {
    "press_sequence": ("button",),
    "choice_reaction": ("button",),
    "set_value": ("slider", "knob", "switch"),
    "hold_stick": ("stick",),
}


@dataclass(frozen=True)
class DeviceTaskConfig:
    """Operating a device: which goal, on which elements, and how a press, a value and success are judged.
    Device and placement are fixed when the scene is built; the rest may change between episodes."""

    goal: Goal = "press_sequence"
    """What the user does: ``press_sequence`` (press buttons in order, or random codes), ``choice_reaction``
    (press the button whose colour a display shows), ``set_value`` (bring a slider, knob or switch to a value and
    hold it) or ``hold_stick`` (tilt a stick in a direction and hold it)."""
    device_path: str = ""
    """The uploaded device (an MJCF ``.xml`` or a ``.zip`` bundle) with the elements to operate."""
    device_position_m: tuple[float, float, float] = bounded((0.50, -0.10, -0.15), at_least=-2, at_most=2)
    """Where the device's origin sits relative to the right shoulder: forward, left, up; each within 2 m."""
    device_euler_deg: tuple[float, float, float] = bounded((0.0, 0.0, 0.0), at_least=-360, at_most=360)
    """The device's orientation as MJCF euler angles (x, y, z, rotating axes), in degrees."""
    elements: tuple[str, ...] = ()
    """The elements the goal uses: buttons to press (empty: every button, by name), or the one slider, knob,
    switch or stick to operate (empty: the device's first of that kind)."""
    sequence: tuple[str, ...] = ()
    """``press_sequence``: the buttons to press, in order, every sequence; empty: random sequences."""
    sequence_length: int = bounded(4, at_least=1, at_most=100)
    """``press_sequence`` without ``sequence``: buttons in each random sequence (repeats allowed, as in a code)."""
    trials_per_episode: int = bounded(8, at_least=1, at_most=1000)
    """Presses, stimuli or settings in an episode; for ``press_sequence`` a whole number of sequences."""
    display: str = ""
    """``choice_reaction``: the display geom that shows the stimulus; empty: the device's only display."""
    stimulus_colours: tuple[tuple[float, ...], ...] = bounded((), at_least=0, at_most=1)
    """``choice_reaction``: the RGBA the display shows for each button of ``elements``; empty: each button's own
    colour (its first geom's)."""
    press_detection: Literal["travel", "force"] = "travel"
    press_travel_fraction: float = bounded(0.5, above=0, at_most=1)
    """A press: the button's travel reaches this fraction of its range..."""
    press_force_n: float = bounded(1.0, above=0, at_most=100)
    """...or (``press_detection = "force"``) the fingertip pushes its touch zone with this force."""
    release_fraction: float = bounded(0.5, above=0, at_most=0.99)
    """A pressed button is released below this fraction of the press threshold."""
    target_values: tuple[float, ...] = bounded((), at_least=0, at_most=1)
    """``set_value``: the values to reach (fractions of the element's range), one drawn per trial; empty: uniform
    in [0.1, 0.9] (a switch: 0 or 1)."""
    directions_deg: tuple[float, ...] = bounded((0.0, 90.0, 180.0, 270.0), at_least=-360, at_most=360)
    """``hold_stick``: directions to tilt towards, one drawn per trial (0: the stick's x axis, 90: its y)."""
    tilt_fraction: float = bounded(0.8, above=0, at_most=1)
    """``hold_stick``: how far to tilt, a fraction of the stick's range."""
    value_tolerance: float = bounded(0.1, above=0, at_most=1)
    """``set_value`` and ``hold_stick``: the largest error (fraction of the range) that counts as reached."""
    hold_time_s: float = bounded(0.3, at_least=0, at_most=10)
    """``set_value`` and ``hold_stick``: how long the value must stay within tolerance."""
    trial_timeout_s: float = bounded(4.0, above=0, at_most=60)
    hit_bonus: float = bounded(8.0, at_least=0, at_most=1000)
    wrong_press_penalty: float = bounded(0.0, at_least=0, at_most=1000)
    """``press_sequence`` and ``choice_reaction``: taken from the reward for a press of the wrong button (0: none,
    as in the paper's choice reaction). Without it a wrong press costs only the bonus missed, and it ends the
    trial as soon as a right one would: a hurried user loses little by brushing a neighbouring key."""
    distance_scale: float = bounded(10.0, above=0, at_most=1000)
    """Steepness of the shaped reward towards the element (the 10 in eq. 7)."""
    value_weight: float = bounded(1.0, at_least=0, at_most=100)
    """``set_value`` and ``hold_stick``: weight of the value error in the reward."""

    def __post_init__(self) -> None:
        # TOML and JSON give lists; the config must stay hashable (compiled scenes are cached by it).
        for name in ("device_position_m", "device_euler_deg", "elements", "sequence", "target_values",
                     "directions_deg"):  # fmt: skip
            object.__setattr__(self, name, tuple(getattr(self, name)))
        object.__setattr__(self, "stimulus_colours", tuple(tuple(c) for c in self.stimulus_colours))
        check_bounds(self)
        if self.goal not in GOALS:
            raise ValueError(f"unknown goal {self.goal!r}; valid: {', '.join(map(repr, GOALS))}")
        if self.press_detection not in ("travel", "force"):
            raise ValueError(f"unknown press_detection {self.press_detection!r}; valid: 'travel', 'force'")
        if len(self.device_position_m) != 3 or len(self.device_euler_deg) != 3:
            raise ValueError("device_position_m and device_euler_deg take three numbers each")
        if self.goal == "press_sequence" and self.trials_per_episode % self._sequence_length:
            raise ValueError(
                f"trials_per_episode ({self.trials_per_episode}) must be a whole number of sequences of "
                f"{self._sequence_length} presses"
            )
        if any(not 0 <= value <= 1 for value in self.target_values):
            raise ValueError("target_values are fractions of the element's range, each within [0, 1]")
        if any(len(colour) != 4 or not all(0 <= v <= 1 for v in colour) for colour in self.stimulus_colours):
            raise ValueError("stimulus_colours are RGBA colours: four numbers within [0, 1] each")
        if self.goal in ("set_value", "hold_stick") and len(self.elements) > 1:
            raise ValueError(f"goal {self.goal!r} operates one element; name at most one in elements")

    @property
    def _sequence_length(self) -> int:
        return len(self.sequence) or self.sequence_length


@dataclass
class BoundElement:
    """An element of the scene's device, bound to the compiled scene."""

    element: Element
    qpos: tuple[int, ...]
    """qpos addresses of its joints (a ball's four)."""
    zone_site: int
    zone_sensor: int
    """sensordata address of its touch zone's sensor."""
    press_axis: np.ndarray
    """World direction a button moves in when pressed (unit)."""
    face_offset_m: np.ndarray
    """From the zone's centre to a button's resting face (world)."""
    radius_m: float
    """Half the element's smaller extent across its press axis: a button's radius."""
    colour: tuple[float, ...]

    def value(self, state: SimState) -> np.ndarray:
        """A button's travel, a slider's, knob's or switch's position, as fractions of the range; a stick's tilt
        (x, y) as fractions of its range, from -1 to 1."""
        low, high = self.element.range
        if self.element.kind != "stick":
            return np.array([(state.qpos[self.qpos[0]] - low) / (high - low)])
        if len(self.qpos) == 2:
            return np.array([state.qpos[a] / (high if state.qpos[a] >= 0 else -low) for a in self.qpos])
        quat = state.qpos[list(self.qpos)]
        rotation = np.zeros(3)
        mujoco.mju_quat2Vel(rotation, quat, 1.0)
        return rotation[:2] / high


def _body_geoms(model: mujoco.MjModel, body: int) -> list[int]:
    """Geoms of ``body`` and of the bodies below it."""
    bodies = {body}
    for other in range(body + 1, model.nbody):
        if model.body_parentid[other] in bodies:
            bodies.add(other)
    return [g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies]


def _matrix(quat: np.ndarray) -> np.ndarray:
    flat = np.zeros(9)
    mujoco.mju_quat2Mat(flat, quat)
    return flat.reshape(3, 3)


def _pose_in(model: mujoco.MjModel, body: int, ancestor: int) -> tuple[np.ndarray, np.ndarray]:
    """Position and rotation of ``body``'s frame in ``ancestor``'s, at the model's rest pose."""
    position, rotation = np.zeros(3), np.eye(3)
    while body != ancestor:
        parent = _matrix(model.body_quat[body])
        position, rotation = model.body_pos[body] + parent @ position, parent @ rotation
        body = int(model.body_parentid[body])
    return position, rotation


def _local_box(model: mujoco.MjModel, body: int) -> tuple[np.ndarray, np.ndarray]:
    """Centre and half extents, in ``body``'s frame, of the box around the geoms it moves."""
    corners = []
    for geom in _body_geoms(model, body):
        position, rotation = _pose_in(model, int(model.geom_bodyid[geom]), body)
        geom_rotation = _matrix(model.geom_quat[geom])
        middle = position + rotation @ (model.geom_pos[geom] + geom_rotation @ model.geom_aabb[geom, :3])
        extent = np.abs(rotation @ geom_rotation) @ model.geom_aabb[geom, 3:]
        corners += [middle - extent, middle + extent]
    if not corners:
        raise ValueError("no geoms")
    low, high = np.min(corners, axis=0), np.max(corners, axis=0)
    return (low + high) / 2, (high - low) / 2


def add_touch_zones(device: mujoco.MjSpec, elements: tuple[Element, ...]) -> None:
    """A box site around each jointed element's moving geoms, with a touch sensor, both ``<element>__zone``."""
    model = device.compile()
    for element in elements:
        if element.kind == "display":
            continue
        body = int(model.jnt_bodyid[model.joint(element.joints[-1]).id])
        try:
            centre, half = _local_box(model, body)
        except ValueError:
            from sim.devices.limits import DeviceRejected

            raise DeviceRejected(
                f"element {element.name!r} moves no geom: give its body a geom the fingertip can touch"
            ) from None
        site = device.body(model.body(body).name).add_site(
            name=element.name + ZONE_SUFFIX,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=centre,
            size=half + ZONE_MARGIN_M,
            group=4,
        )
        device.add_sensor(
            name=element.name + ZONE_SUFFIX,
            type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=site.name,
        )


def new_presses(levels: np.ndarray, held: np.ndarray, threshold: float, release: float) -> tuple[int, np.ndarray]:
    """The button pressed now (the one furthest past ``threshold`` among those that just reached it; -1 for
    none) and which buttons are held down; a held button is let go below ``release``."""
    now_held = np.where(held, levels >= release, levels >= threshold)
    rising = now_held & ~held
    if not rising.any():
        return -1, now_held
    return int(np.argmax(np.where(rising, levels, -np.inf))), now_held


class DeviceTask:
    prefix = "device/"
    needs_contacts = True

    def __init__(self, config: DeviceTaskConfig, landmarks: BodyLandmarks):
        self.config = config
        self._origin = landmarks.shoulder + np.array(config.device_position_m)
        self.bound: list[BoundElement] = []
        """The elements the goal operates, in ``elements`` order."""
        self.buttons: list[BoundElement] = []
        """Every button of the device (presses of any of them count), by name."""
        self._display = -1
        self._held = np.zeros(0, dtype=bool)
        self.levels = np.zeros(0)
        """Each button's press level this step (travel fraction or force, as detected)."""
        self.button_forces_n = np.zeros(0)
        self.target = 0
        """Index (into ``bound``) of the element to operate now."""
        self.goal_value = np.zeros(1)
        """``set_value``/``hold_stick``: the value to reach (a fraction; a stick's x and y)."""
        self.trials_done = 0
        self._trial_s = 0.0
        self._within_s = 0.0
        self._sequence: list[int] = []
        self.target_details_size = 2 if config.goal in ("set_value", "hold_stick") else 0
        self._target_position = self._origin.copy()
        self._value_error = np.zeros(0)

    # -- scene --------------------------------------------------------------------------------
    @property
    def focus_point(self) -> np.ndarray:
        return self._origin

    def build(self) -> mujoco.MjSpec:
        from sim.devices.placement import attach_device

        c = self.config
        if not c.device_path:
            raise ValueError("a device task operates a device: set device_path (over the API: the job's device)")
        spec = mujoco.MjSpec()
        attach_device(
            spec, Path(c.device_path), self._origin, c.device_euler_deg, DEVICE_PREFIX, touchable=True,
            prepare=lambda device: add_touch_zones(device, find_elements(device.compile())),
        )  # fmt: skip
        return spec

    def bind(self, model: mujoco.MjModel) -> None:
        c = self.config
        prefix = self.prefix + DEVICE_PREFIX
        elements = {element.name: element for element in find_elements(model, prefix)}
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)

        def bound(element: Element) -> BoundElement:
            joints = [model.joint(prefix + name) for name in element.joints]
            qpos = tuple(
                address
                for joint in joints
                for address in range(joint.qposadr[0], joint.qposadr[0] + (4 if joint.type[0] == 1 else 1))
            )
            site = model.site(prefix + element.name + ZONE_SUFFIX).id
            sensor = int(model.sensor(prefix + element.name + ZONE_SUFFIX).adr[0])
            rotation = data.site_xmat[site].reshape(3, 3)
            half = model.site_size[site] - ZONE_MARGIN_M
            axis = data.xaxis[joints[0].id].copy()
            axis /= np.linalg.norm(axis)
            # The box's extent along the press axis, and its smaller half width across it.
            along = np.abs(rotation.T @ axis)
            extent = float(along @ half)
            across = np.delete(half, int(np.argmax(along))) if element.kind == "button" else np.sort(half)[1:]
            body = int(model.jnt_bodyid[joints[0].id])
            geoms = _body_geoms(model, body)
            colour = tuple(float(v) for v in model.geom_rgba[geoms[0]]) if geoms else (1.0, 1.0, 1.0, 1.0)
            return BoundElement(element, qpos, site, sensor, axis, -axis * extent, float(np.min(across)), colour)

        self.buttons = [bound(e) for e in elements.values() if e.kind == "button"]
        kinds = GOAL_KINDS[c.goal]
        if c.elements or c.sequence:
            named = list(dict.fromkeys([*c.elements, *c.sequence]))
            missing = [name for name in named if name not in elements or elements[name].kind not in kinds]
            if missing:
                offered = [name for name, e in elements.items() if e.kind in kinds]
                raise ValueError(
                    f"the device has no {' or '.join(kinds)} named {', '.join(map(repr, missing))} for goal "
                    f"{c.goal!r}; it has: {', '.join(offered) or 'none'}"
                )
        else:
            named = [name for name, e in elements.items() if e.kind in kinds][: None if kinds == ("button",) else 1]
            if not named:
                raise ValueError(f"goal {c.goal!r} needs a {' or '.join(kinds)}, and the device has none")
        by_name = {b.element.name: b for b in self.buttons}
        self.bound = [by_name[name] if name in by_name else bound(elements[name]) for name in named]
        self._held = np.zeros(len(self.buttons), dtype=bool)
        self.levels = np.zeros(len(self.buttons))
        self.button_forces_n = np.zeros(len(self.buttons))
        if c.goal == "choice_reaction":
            displays = [name for name, e in elements.items() if e.kind == "display"]
            name = c.display or (displays[0] if len(displays) == 1 else "")
            if name not in displays:
                raise ValueError(
                    f"goal 'choice_reaction' shows its stimulus on a display: name one in display (the device's "
                    f"displays: {', '.join(displays) or 'none'})"
                )
            self._display = model.geom(prefix + name).id
            if c.stimulus_colours and len(c.stimulus_colours) != len(self.bound):
                raise ValueError(
                    f"stimulus_colours gives {len(c.stimulus_colours)} colours for {len(self.bound)} buttons"
                )

    # -- what the user perceives --------------------------------------------------------------
    @property
    def target_element(self) -> BoundElement:
        return self.bound[self.target]

    def element_point(self, element: BoundElement, state: SimState) -> np.ndarray:
        """Where the fingertip operates ``element`` now: a button's face, another element's handle."""
        centre = state.site_xpos[element.zone_site]
        return centre + element.face_offset_m if element.element.kind == "button" else centre.copy()

    @property
    def target_position(self) -> np.ndarray:
        return self._target_position

    @property
    def target_radius_m(self) -> float:
        return self.target_element.radius_m

    def value_error(self, state: SimState) -> np.ndarray:
        """``set_value``/``hold_stick``: the element's value minus the goal's."""
        return self.target_element.value(state) - self.goal_value

    def target_details(self) -> np.ndarray:
        details = np.zeros(2)
        error = self._value_error
        details[: len(error)] = error
        return details

    # -- episode ------------------------------------------------------------------------------
    def reset(self, model: mujoco.MjModel, state: SimState, rng: np.random.Generator) -> None:
        self.trials_done = 0
        self._held[:] = False
        self.levels[:] = 0.0
        self.button_forces_n[:] = 0.0
        self._sequence = []
        self._next_trial(model, state, rng)

    def _next_trial(self, model: mujoco.MjModel, state: SimState, rng: np.random.Generator) -> None:
        c = self.config
        if c.goal == "press_sequence":
            if not self._sequence:
                if c.sequence:
                    names = [b.element.name for b in self.bound]
                    self._sequence = [names.index(name) for name in c.sequence]
                else:
                    self._sequence = [int(i) for i in rng.integers(len(self.bound), size=c.sequence_length)]
            self.target = self._sequence.pop(0)
        elif c.goal == "choice_reaction":
            self.target = int(rng.integers(len(self.bound)))
            colours = c.stimulus_colours or [b.colour for b in self.bound]
            model.geom_rgba[self._display] = colours[self.target]
        elif c.goal == "set_value":
            self.target = 0
            if c.target_values:
                value = c.target_values[int(rng.integers(len(c.target_values)))]
            elif self.target_element.element.kind == "switch":
                value = float(rng.integers(2))
            else:
                value = float(rng.uniform(0.1, 0.9))
            self.goal_value = np.array([value])
        else:
            self.target = 0
            angle = math.radians(c.directions_deg[int(rng.integers(len(c.directions_deg)))])
            self.goal_value = c.tilt_fraction * np.array([math.cos(angle), math.sin(angle)])
        self._trial_s = 0.0
        self._within_s = 0.0
        self._observe_target(state)

    def _observe_target(self, state: SimState, value_error: np.ndarray | None = None) -> None:
        """What the user perceives of the element to operate now; ``value_error``: already computed this step."""
        self._target_position = self.element_point(self.target_element, state)
        if value_error is None:
            value_error = self.value_error(state) if self.target_details_size else np.zeros(0)
        self._value_error = value_error

    @property
    def sequence_index(self) -> int:
        """``press_sequence``: the sequence the current press belongs to, within the episode."""
        return self.trials_done // self.config._sequence_length

    def step(
        self, model: mujoco.MjModel, state: SimState, fingertip: np.ndarray, dt_s: float, rng: np.random.Generator
    ) -> TaskStep:
        c = self.config
        self._trial_s += dt_s
        self.button_forces_n = np.array([max(state.sensordata[b.zone_sensor], 0.0) for b in self.buttons])
        if c.press_detection == "force":
            self.levels, threshold = self.button_forces_n, c.press_force_n
        else:
            self.levels = np.array([b.value(state)[0] for b in self.buttons])
            threshold = c.press_travel_fraction
        pressed, self._held = new_presses(self.levels, self._held, threshold, c.release_fraction * threshold)
        target = self.target_element
        offset = fingertip - self.element_point(target, state)
        distance = math.sqrt(float(offset @ offset))
        reward = shaped_reward(distance, c.distance_scale)
        pressed_name = self.buttons[pressed].element.name if pressed >= 0 else ""
        error = 0.0
        value_error = None
        if c.goal in ("press_sequence", "choice_reaction"):
            hit = pressed >= 0 and pressed_name == target.element.name
            wrong = pressed >= 0 and not hit
        else:
            value_error = self.value_error(state)
            error = float(np.linalg.norm(value_error))
            within = error <= c.value_tolerance
            self._within_s = self._within_s + dt_s if within else 0.0
            hit = within and self._within_s >= c.hold_time_s - 1e-9
            wrong = False
            reward -= c.value_weight * error
        timeout = not (hit or wrong) and self._trial_s >= c.trial_timeout_s - 1e-9
        if hit:
            reward = c.hit_bonus
        elif wrong:
            reward -= c.wrong_press_penalty
        events: dict[str, bool | int | float] = {
            "target_index": self.trials_done,
            "target_element": self.target,
            "pressed_button": pressed,
            "distance_to_target_m": distance,
            "value_error": error,
            "hit": hit,
            "wrong_press": wrong,
            "timeout": timeout,
            "new_target": False,
        }
        terminated = False
        if hit or wrong or timeout:
            self.trials_done += 1
            terminated = self.trials_done >= c.trials_per_episode
            if not terminated:
                # A wrong or missed key spoils its code, and the user goes on to the code's end, as people do.
                self._next_trial(model, state, rng)
                events["new_target"] = True
        if not events["new_target"]:
            self._observe_target(state, value_error)
        return TaskStep(reward_terms={"device": reward}, events=events, terminated=terminated)

    # -- stateful information -----------------------------------------------------------------
    def stateful_space(self) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)

    def stateful_observation(self) -> np.ndarray:
        left = (self.config.trials_per_episode - self.trials_done) / self.config.trials_per_episode
        return np.array([2 * left - 1], dtype=np.float32)
