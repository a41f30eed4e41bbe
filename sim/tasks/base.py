"""What every task provides to the environment."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import mujoco
import numpy as np
from gymnasium import spaces

from sim.physics import SimState


@dataclass
class TaskStep:
    """The outcome of one control step, before the effort cost is subtracted."""

    reward_terms: dict[str, float]
    """Named reward components; the task reward is their sum."""
    events: dict[str, bool | int | float] = field(default_factory=dict)
    """Task events for ``info`` (hits, target changes, ...)."""
    terminated: bool = False
    truncated: bool = False
    """The task's time limit ran out; unlike ``terminated`` the state itself is not final."""


class Task(Protocol):
    """A declared interactive task: scene objects, state machine, reward and stateful information.

    The environment calls ``build`` once on the scene spec, ``bind`` once on the compiled model,
    then ``reset`` at the start of each episode and ``step`` after every control step.
    """

    #: Prefix under which the task's scene objects are attached.
    prefix: str
    #: Whether anything in the scene can touch the fingertip (contacts are skipped otherwise).
    needs_contacts: bool

    @property
    def focus_point(self) -> np.ndarray:
        """A world point the eye camera looks at."""
        ...

    def build(self) -> mujoco.MjSpec: ...

    def bind(self, model: mujoco.MjModel) -> None: ...

    def reset(self, model: mujoco.MjModel, state: SimState, rng: np.random.Generator) -> None: ...

    def step(
        self, model: mujoco.MjModel, state: SimState, fingertip: np.ndarray, dt_s: float, rng: np.random.Generator
    ) -> TaskStep: ...

    def stateful_space(self) -> spaces.Box: ...

    def stateful_observation(self) -> np.ndarray: ...
