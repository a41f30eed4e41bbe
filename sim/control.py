"""Muscle control and effort (paper eqs. 2 and 3), as pure functions."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from sim.bounds import bounded, check_bounds

ControlMode = Literal["relative", "absolute"]


@dataclass(frozen=True)
class ControlConfig:
    """How policy actions become muscle excitations, and what effort costs."""

    mode: ControlMode = "relative"
    """``relative``: eq. (2), actions shift the current activation; ``absolute``: actions are excitations."""
    effort_weight: float = bounded(1e-4, at_least=0, at_most=1)
    """Weight of the neural effort (eq. 3) subtracted from the reward; 0 switches effort off."""
    motor_noise_level: float = bounded(0.0, at_least=0, at_most=1)
    """Standard deviation of signal-dependent noise, relative to each excitation (0: none)."""
    excitation_change_weight: float = bounded(0.0, at_least=0, at_most=100)
    """Weight of the sum of squared changes in excitation from one control step to the next, subtracted
    from the reward (0: none, the paper's). A policy that flips muscles on and off every step makes the
    hand tremble; this cost makes the steady, smoothly changing command the cheaper one."""

    def __post_init__(self) -> None:
        if self.mode not in ("relative", "absolute"):
            raise ValueError(f"unknown control mode {self.mode!r}; valid: 'relative', 'absolute'")
        check_bounds(self)


def muscle_excitation(action: np.ndarray, activation: np.ndarray, mode: ControlMode) -> np.ndarray:
    """Excitations in [0, 1] for each muscle.

    Relative control, eq. (2): ``clip01(m_prev + clip(a', -1, 1))`` with ``m_prev`` the muscle's
    current activation. Absolute control maps ``[-1, 1]`` linearly onto ``[0, 1]``.
    """
    # np.minimum/np.maximum instead of np.clip: this runs every control step and np.clip's
    # dispatch costs more than the arithmetic for 26 values.
    action = np.minimum(np.maximum(action, -1.0), 1.0)
    if mode == "relative":
        excitation = activation + action
        return np.minimum(np.maximum(excitation, 0.0, out=excitation), 1.0, out=excitation)
    return (action + 1.0) / 2.0


def neural_effort(excitation: np.ndarray) -> float:
    """Eq. (3): the sum of squared excitations."""
    return float(np.dot(excitation, excitation))


def excitation_change(excitation: np.ndarray, previous: np.ndarray) -> float:
    """The sum of squared changes in excitation since the previous control step."""
    change = excitation - previous
    return float(np.dot(change, change))


def add_motor_noise(excitation: np.ndarray, level: float, rng: np.random.Generator) -> np.ndarray:
    """Signal-dependent noise: Gaussian with a standard deviation proportional to the excitation."""
    if level == 0.0:
        return excitation
    noisy = excitation * (1.0 + level * rng.standard_normal(excitation.shape))
    return np.clip(noisy, 0.0, 1.0)
