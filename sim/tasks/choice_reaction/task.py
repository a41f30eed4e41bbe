"""Choice reaction (paper §4.3.2): press the button whose colour the screen shows.

Four coloured push buttons sit in a row on a panel in front of the user, a screen above them;
all are in the eye's view. The screen shows the colour of the button to press. A button counts as
pressed when the force of the fingertip on its cap (a touch sensor) rises above
``press_force_n`` — a real contact against the button's spring. Pressing a button, any button,
or ``trial_timeout_s`` passing ends the trial and the screen shows the next stimulus, drawn
uniformly (repeats allowed); a button must be released below the force threshold before it
can be pressed again. ``stimuli_per_episode`` trials make an episode.

Reward, eq. (7), with d the distance from the fingertip to the centre of the target button's face::

    r = hit_bonus                                        when the target button is pressed
        (exp(-distance_scale * d) - 1) / distance_scale  otherwise

The environment subtracts the effort cost. Stateful information: the stimuli left in the
episode, scaled to [-1, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from gymnasium import spaces

from sim.assets import button_panel
from sim.body import BodyLandmarks
from sim.bounds import bounded, check_bounds
from sim.physics import SimState
from sim.tasks.base import TaskStep
from sim.tasks.pointing.task import shaped_reward

BUTTON_COLOURS = {
    "red": (0.9, 0.1, 0.1, 1.0),
    "green": (0.1, 0.8, 0.1, 1.0),
    "blue": (0.1, 0.2, 0.9, 1.0),
    "yellow": (0.9, 0.85, 0.1, 1.0),
}
"""The buttons' colours, left to right as the user sees them."""


@dataclass(frozen=True)
class ChoiceReactionConfig:
    """Choice-reaction parameters; the trial structure and reward are the paper's (§4.3.2), the
    panel's layout and the buttons' mechanics are this implementation's choice. Layout and
    mechanics are fixed when the scene is built; the force threshold, trial structure and reward
    may change between episodes (a curriculum)."""

    panel_offset_forward_m: float = bounded(0.50, at_least=-2, at_most=2)
    """Position of the button row's centre on the panel relative to the shoulder: forward..."""
    panel_offset_right_m: float = bounded(0.10, at_least=-2, at_most=2)
    """...to the right..."""
    panel_offset_up_m: float = bounded(-0.15, at_least=-2, at_most=2)
    """...and up (negative: below the shoulder)."""
    button_spacing_m: float = bounded(0.12, above=0, at_most=1)
    button_radius_m: float = bounded(0.03, above=0, at_most=0.2)
    button_travel_m: float = bounded(0.01, above=0, at_most=0.1)
    button_stiffness_n_per_m: float = bounded(150.0, at_least=0, at_most=10_000)
    """Return spring: 1.5 N at full travel."""
    button_damping_ns_per_m: float = bounded(1.0, at_least=0, at_most=1000)
    press_force_n: float = bounded(1.0, above=0, at_most=100)
    """A press needs this normal force on the cap (the paper's 'suitable force')."""
    screen_up_m: float = bounded(0.18, at_least=-2, at_most=2)
    """Height of the screen's centre above the button row."""
    trial_timeout_s: float = bounded(4.0, above=0, at_most=60)
    stimuli_per_episode: int = bounded(10, at_least=1, at_most=1000)
    hit_bonus: float = bounded(8.0, at_least=0, at_most=1000)
    distance_scale: float = bounded(10.0, above=0, at_most=1000)
    """Steepness of the shaped reward (the 10 in eq. 7)."""

    def __post_init__(self) -> None:
        check_bounds(self)
        if self.button_spacing_m <= 2 * self.button_radius_m:
            raise ValueError("buttons overlap: need button_spacing_m > 2 * button_radius_m")


def new_presses(forces_n: np.ndarray, were_pressed: np.ndarray, threshold_n: float) -> tuple[int, np.ndarray]:
    """The button pressed now (the strongest whose force just rose above the threshold; -1 for
    none) and which buttons are held down."""
    held = forces_n > threshold_n
    rising = held & ~were_pressed
    if not rising.any():
        return -1, held
    return int(np.argmax(np.where(rising, forces_n, -np.inf))), held


class ChoiceReactionTask:
    prefix = "choice_reaction/"
    needs_contacts = True

    def __init__(self, config: ChoiceReactionConfig, landmarks: BodyLandmarks):
        self.config = config
        c = config
        # The body faces +x with +y to its left, so "right" is -y.
        self._row_centre = landmarks.shoulder + np.array(
            [c.panel_offset_forward_m, -c.panel_offset_right_m, c.panel_offset_up_m]
        )
        count = len(BUTTON_COLOURS)
        # Left to right as the user sees them: decreasing y.
        self._lateral = [(count - 1) / 2 * c.button_spacing_m - i * c.button_spacing_m for i in range(count)]
        face = -button_panel.cap_face_offset_m(c.button_travel_m)
        self.button_faces = np.array([self._row_centre + np.array([face, y, 0.0]) for y in self._lateral])
        """Centres of the resting buttons' faces (world, m), one row per button."""
        self.stimulus = 0
        self.stimuli_done = 0
        self._trial_s = 0.0
        self._held = np.zeros(count, dtype=bool)
        self.button_forces_n = np.zeros(count)
        self._touch: np.ndarray = np.zeros(0, dtype=int)
        self._buttons_qpos: np.ndarray = np.zeros(0, dtype=int)
        self._screen = -1

    @property
    def button_count(self) -> int:
        return len(BUTTON_COLOURS)

    @property
    def target_position(self) -> np.ndarray:
        """The face of the button to press (for the target perception)."""
        return self.button_faces[self.stimulus]

    @property
    def target_radius_m(self) -> float:
        return self.config.button_radius_m

    # -- scene --------------------------------------------------------------------------------
    @property
    def focus_point(self) -> np.ndarray:
        """Where the eye looks: between the buttons and the screen."""
        return self._row_centre + np.array([0.0, 0.0, self.config.screen_up_m / 2])

    def build(self) -> mujoco.MjSpec:
        c = self.config
        spec = mujoco.MjSpec()
        panel = button_panel.get_spec(
            self._lateral,
            list(BUTTON_COLOURS.values()),
            c.button_radius_m,
            c.button_travel_m,
            c.button_stiffness_n_per_m,
            c.button_damping_ns_per_m,
            c.screen_up_m,
        )
        spec.attach(panel, prefix="panel/", frame=spec.worldbody.add_frame(pos=self._row_centre))
        return spec

    def bind(self, model: mujoco.MjModel) -> None:
        p = self.prefix + "panel/"
        self._touch = np.array([model.sensor(f"{p}touch_{i}").adr[0] for i in range(self.button_count)])
        self._buttons_qpos = np.array([model.joint(f"{p}button_{i}").qposadr[0] for i in range(self.button_count)])
        self._screen = model.geom(p + "screen").id

    def button_depths_m(self, state: SimState) -> np.ndarray:
        """How far each button is pushed in."""
        return state.qpos[self._buttons_qpos].copy()

    # -- episode ------------------------------------------------------------------------------
    def reset(self, model: mujoco.MjModel, state: SimState, rng: np.random.Generator) -> None:
        self.stimuli_done = 0
        self._held[:] = False
        self.button_forces_n[:] = 0.0
        self._show(model, rng)

    def _show(self, model: mujoco.MjModel, rng: np.random.Generator) -> None:
        self.stimulus = int(rng.integers(self.button_count))
        model.geom_rgba[self._screen] = list(BUTTON_COLOURS.values())[self.stimulus]
        self._trial_s = 0.0

    def step(
        self, model: mujoco.MjModel, state: SimState, fingertip: np.ndarray, dt_s: float, rng: np.random.Generator
    ) -> TaskStep:
        c = self.config
        self._trial_s += dt_s
        self.button_forces_n = np.maximum(state.sensordata[self._touch], 0.0)
        pressed, self._held = new_presses(self.button_forces_n, self._held, c.press_force_n)
        hit = pressed == self.stimulus
        wrong = pressed >= 0 and not hit
        timeout = pressed < 0 and self._trial_s >= c.trial_timeout_s - 1e-9
        offset = fingertip - self.target_position
        distance = math.sqrt(float(offset @ offset))
        reward = c.hit_bonus if hit else shaped_reward(distance, c.distance_scale)
        events: dict[str, bool | int | float] = {
            "target_index": self.stimuli_done,
            "stimulus": self.stimulus,
            "pressed_button": pressed,
            "distance_to_target_m": distance,
            "hit": hit,
            "wrong_press": wrong,
            "timeout": timeout,
            "new_target": False,
        }
        terminated = False
        if hit or wrong or timeout:
            self.stimuli_done += 1
            terminated = self.stimuli_done >= c.stimuli_per_episode
            if not terminated:
                self._show(model, rng)
                events["new_target"] = True
        return TaskStep(reward_terms={"choice_reaction": reward}, events=events, terminated=terminated)

    # -- stateful information -----------------------------------------------------------------
    def stateful_space(self) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)

    def stateful_observation(self) -> np.ndarray:
        left = (self.config.stimuli_per_episode - self.stimuli_done) / self.config.stimuli_per_episode
        return np.array([2 * left - 1], dtype=np.float32)
