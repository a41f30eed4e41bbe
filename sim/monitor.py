"""Watching an evaluation while it runs: MuJoCo's warnings per episode, and the stop flag at every step.

MuJoCo flags trouble in ``MjData.warning``: a NaN, infinite or huge position, velocity or acceleration
means the simulation is unstable, and MuJoCo resets the whole state (the arm too) to the model's defaults
and carries on; it also zeroes bad controls and drops contacts or constraints that do not fit. A device
with an absurd stiffness or mass makes the first happen on every step, and an evaluation that ignored it
reported 0 % success for an arm that never got to move. :class:`EpisodeMonitor` reads and clears the
counters after every control step, ends an episode at its first reset (what follows is not the user's
movement), logs one line per affected episode, and gives the ``warnings`` entry of ``summary.json``. Once
more than half of the episodes asked for were unstable it raises :class:`UnstableSimulation`: nothing the
evaluation could still report would mean anything.
"""

from __future__ import annotations

import logging
import threading
from collections import Counter, defaultdict
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Literal

import mujoco
import numpy as np

from sim.config import ConfigError
from sim.devices.limits import UNSTABLE_DEVICE_ADVICE

logger = logging.getLogger(__name__)

UNSTABLE_EPISODES_MAX_FRACTION = 0.5
"""An evaluation fails once more than this fraction of the episodes asked for were unstable."""
PLACES_SHOWN = 3
"""Joints or actuators named per warning kind in the messages."""


class UnstableSimulation(ConfigError):
    """The device or the task parameters make the simulation unstable; the message says where, in one line."""


class EvaluationStopped(Exception):
    """The stop flag was set while an evaluation ran."""


@dataclass(frozen=True)
class WarningKind:
    name: str
    """The kind's key in ``summary.json``."""
    warning: mujoco.mjtWarning
    meaning: str
    resets: bool
    """MuJoCo resets the simulation when it raises this: the simulation is unstable."""
    index: Literal["dof", "qpos", "actuator"] | None
    """What MuJoCo's ``lastinfo`` counts: a degree of freedom, a qpos address, an actuator, or nothing."""


WARNING_KINDS = (
    WarningKind("bad_qacc", mujoco.mjtWarning.mjWARN_BADQACC, "NaN, infinite or huge acceleration", True, "dof"),
    WarningKind("bad_qvel", mujoco.mjtWarning.mjWARN_BADQVEL, "NaN, infinite or huge velocity", True, "dof"),
    WarningKind("bad_qpos", mujoco.mjtWarning.mjWARN_BADQPOS, "NaN, infinite or huge position", True, "qpos"),
    WarningKind("bad_ctrl", mujoco.mjtWarning.mjWARN_BADCTRL, "NaN, infinite or huge control, zeroed", False,
                "actuator"),
    WarningKind("contact_full", mujoco.mjtWarning.mjWARN_CONTACTFULL, "contacts dropped: too many", False, None),
    WarningKind("constraint_full", mujoco.mjtWarning.mjWARN_CNSTRFULL, "constraints dropped: too many", False,
                None),
    WarningKind("inertia", mujoco.mjtWarning.mjWARN_INERTIA, "inertia matrix close to singular", False, "dof"),
)  # fmt: skip


def _at(places: set[str]) -> str:
    named = sorted(places - {""})
    return f" at {', '.join(named[:PLACES_SHOWN])}" if named else ""


def _ignore(message: str) -> None:
    """MuJoCo's own report of a warning: one printed line each time, appended to ``MUJOCO_LOG.TXT`` in the
    working directory. The monitor counts the warnings and reports them itself, once per episode."""


class EpisodeMonitor:
    """Counts MuJoCo's warnings in each episode of ``env`` and raises :class:`EvaluationStopped` at the
    first step after ``stop`` is set. Use it as a context manager: inside, MuJoCo prints no warnings.

    The runner calls :meth:`after_step` after every control step (it returns whether MuJoCo reset the
    simulation, which ends the episode) and :meth:`end_episode` after every episode.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, episodes: int, stop: threading.Event | None):
        self._model = model
        self._data = data
        self._episodes = episodes
        self._stop = stop
        self._previous_handler: Any = None
        self._episode_steps = 0
        self._episode_counts: Counter[str] = Counter()
        self._episode_places: defaultdict[str, set[str]] = defaultdict(set)
        self._places: defaultdict[str, set[str]] = defaultdict(set)
        self._steps: Counter[str] = Counter()
        self._episodes_with: Counter[str] = Counter()
        self.episodes_done = 0
        self.episodes_affected = 0
        self.episodes_unstable = 0

    def __enter__(self) -> EpisodeMonitor:
        self._previous_handler = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(_ignore)
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, traceback: TracebackType | None
    ) -> None:
        mujoco.set_mju_user_warning(self._previous_handler)

    def after_step(self) -> bool:
        """Count and clear the warnings of the step just taken; True if MuJoCo reset the simulation."""
        if self._stop is not None and self._stop.is_set():
            raise EvaluationStopped(f"stopped in episode {self.episodes_done + 1} of {self._episodes}")
        self._episode_steps += 1
        reset = False
        warnings = self._data.warning
        for kind in WARNING_KINDS:
            stat = warnings[kind.warning]
            if stat.number:
                self._episode_counts[kind.name] += 1
                self._episode_places[kind.name].add(self._place(kind, stat.lastinfo))
                stat.number = 0  # MuJoCo keeps 1 after its reset: clearing it lets the next step count
                reset = reset or kind.resets
        return reset

    def end_episode(self) -> None:
        """Close the episode's count; log a line if MuJoCo warned in it; raise once most episodes were unstable."""
        episode = self.episodes_done
        steps, counts, places = self._episode_steps, self._episode_counts, self._episode_places
        self.episodes_done += 1
        self._episode_steps, self._episode_counts, self._episode_places = 0, Counter(), defaultdict(set)
        if not counts:
            return
        self.episodes_affected += 1
        self._steps.update(counts)
        self._episodes_with.update(counts.keys())
        for name, found in places.items():
            self._places[name] |= found
        unstable = any(kind.resets and kind.name in counts for kind in WARNING_KINDS)
        self.episodes_unstable += unstable
        details = "; ".join(f"{name} in {n} of {steps} steps{_at(places[name])}" for name, n in counts.items())
        logger.warning(
            "episode %d: MuJoCo warned (%s)%s", episode, details, ", unstable: it ended there" if unstable else ""
        )
        if self.episodes_unstable > UNSTABLE_EPISODES_MAX_FRACTION * self._episodes:
            raise UnstableSimulation(
                f"the simulation is unstable: MuJoCo had to reset it in {self.episodes_unstable} of "
                f"{self.episodes_done} episodes ({self._kinds_text(resetting=True)}); {UNSTABLE_DEVICE_ADVICE}"
            )

    def summary(self) -> dict[str, Any] | None:
        """The ``warnings`` entry of ``summary.json``; None if MuJoCo never warned."""
        if not self.episodes_affected:
            return None
        if self.episodes_unstable:
            message = (
                f"The simulation was unstable in {self.episodes_unstable} of {self.episodes_done} episodes "
                f"({self._kinds_text(resetting=True)}): MuJoCo reset it and each of those episodes ended there, "
                f"so the figures leave out the rest of them; {UNSTABLE_DEVICE_ADVICE}."
            )
        else:
            message = (
                f"MuJoCo warned in {self.episodes_affected} of {self.episodes_done} episodes "
                f"({self._kinds_text(resetting=False)}); the figures may be off."
            )
        return {
            "message": message,
            "episodes": self.episodes_done,
            "episodes_affected": self.episodes_affected,
            "episodes_unstable": self.episodes_unstable,
            "kinds": {
                kind.name: {
                    "meaning": kind.meaning,
                    "episodes": self._episodes_with[kind.name],
                    "steps": self._steps[kind.name],
                    "where": sorted(self._places[kind.name] - {""}),
                }
                for kind in WARNING_KINDS
                if self._steps[kind.name]
            },
        }

    def _kinds_text(self, resetting: bool) -> str:
        parts = []
        for kind in WARNING_KINDS:
            if (kind.resets or not resetting) and self._steps[kind.name]:
                parts.append(f"{kind.meaning}{_at(self._places[kind.name])}")
        return "; ".join(parts)

    def _place(self, kind: WarningKind, info: int) -> str:
        """The joint or actuator MuJoCo's ``lastinfo`` points at, as ``joint 'name'``; empty if none."""
        model = self._model
        if kind.index == "dof" and 0 <= info < model.nv:
            return f"joint '{model.joint(int(model.dof_jntid[info])).name}'"
        if kind.index == "qpos" and 0 <= info < model.nq:
            joint = int(np.searchsorted(model.jnt_qposadr, info, side="right")) - 1
            return f"joint '{model.joint(joint).name}'"
        if kind.index == "actuator" and 0 <= info < model.nu:
            return f"actuator '{model.actuator(info).name}'"
        return ""
