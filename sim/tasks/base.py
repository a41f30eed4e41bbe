"""What a task is: its declaration (:class:`TaskEntry`, one per task folder) and what it provides to the
environment (:class:`Task`, :class:`TaskStep`)."""

from __future__ import annotations

import functools
import importlib.resources
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import mujoco
import numpy as np
from gymnasium import spaces

from sim.perception import VisionConfig
from sim.physics import SimState
from sim.registration import env_id
from sim.results import SCHEMA, ResultsSchema
from sim.schema import config_schema


@dataclass(frozen=True)
class TrialEvents:
    """Which events of a step's ``info`` end a trial, and which of those count as a success; training's
    success rate is the successes over the trials of each episode. A task without trials declares none."""

    success: tuple[str, ...] = ()
    """Events that end a trial successfully (a hit)."""
    failure: tuple[str, ...] = ()
    """Events that end a trial unsuccessfully (a timeout, a wrong press)."""

    def succeeded(self, info: Mapping[str, Any]) -> bool:
        return any(info.get(event) for event in self.success)

    def ended(self, info: Mapping[str, Any]) -> bool:
        return self.succeeded(info) or any(info.get(event) for event in self.failure)


class EpisodeTrials:
    """Counts each environment's trials of a vectorised run; :meth:`step` returns the success rate of every
    episode that ended at that step, as ``(env index, successes / trials)``, ``None`` for one without trials."""

    def __init__(self, events: TrialEvents, n_envs: int):
        self.events = events
        self._hits, self._trials = np.zeros(n_envs), np.zeros(n_envs)

    def step(self, infos: Sequence[Mapping[str, Any]], dones: Iterable[bool]) -> list[tuple[int, float | None]]:
        ended: list[tuple[int, float | None]] = []
        for index, (info, done) in enumerate(zip(infos, dones, strict=True)):
            self._hits[index] += self.events.succeeded(info)
            self._trials[index] += self.events.ended(info)
            if done:
                trials = self._trials[index]
                ended.append((index, float(self._hits[index] / trials) if trials else None))
                self._hits[index] = self._trials[index] = 0
        return ended


@dataclass(frozen=True)
class TaskEntry:
    """A task's declaration: ``TASK = TaskEntry(...)`` in the ``__init__`` of its folder, ``sim/tasks/<name>/``.

    The registry (:mod:`sim.tasks`) finds it there and fills in ``name`` and ``package``; everything else
    about the task (its Gymnasium id, its description for the platform, training's success counting, the
    evaluation run for it, the contract of its result files in ``results.json``) is derived from it.
    """

    config_class: type
    """The task's frozen config dataclass; its fields are the task's parameters."""
    task_class: type
    """Built as ``task_class(config, landmarks)``; see :class:`Task`."""
    evaluation: str
    """The task's evaluation, a :class:`sim.evaluation.TaskEvaluation`, as ``"module:function"``: it is imported
    only when an evaluation runs, so that declaring a task loads neither torch nor matplotlib."""
    default_vision: VisionConfig | None
    """Vision the paper gives this task; ``None`` for none."""
    default_tactile: bool
    trial_events: TrialEvents = TrialEvents()
    title: str = ""
    """The task's name for people."""
    job_parameters: tuple[str, ...] = ()
    """Fields of ``config_class`` an evaluation job may set instead of the trained user's values."""
    takes_devices: bool = False
    """Whether an evaluation may place a designer's device in the scene (its ``target*`` sites as targets)."""
    name: str = ""
    """The folder's name, set by the registry."""
    package: str = ""
    """The folder as a package (``sim.tasks.pointing``), set by the registry."""

    @property
    def env_id(self) -> str:
        return env_id(self.name)

    @functools.cached_property
    def results(self) -> ResultsSchema:
        """What the task's evaluation files hold: ``results.json`` in its folder with the shared part."""
        return ResultsSchema.load(importlib.resources.files(self.package) / SCHEMA)

    def describe(self) -> dict[str, Any]:
        """What the platform shows of the task (``python -m sim.tasks``): its parameters as JSON Schema, those
        a job may set, and its variants."""
        parameters = config_schema(self.config_class)
        variants = parameters["properties"].get("variant", {}).get("enum", [])
        return {
            "name": self.name,
            "title": self.title or self.name.replace("_", " ").capitalize(),
            "env_id": self.env_id,
            "description": parameters["description"],
            "parameters": parameters,
            "job_parameters": config_schema(self.config_class, self.job_parameters),
            "variants": variants,
            "takes_devices": self.takes_devices,
        }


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
