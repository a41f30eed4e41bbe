"""The simulation state that tasks, perception and control read and write.

A single environment owns an ``MjData``. Inside a batched vector env the same code runs on one
row of ``mujoco.batch.Batch``'s bound arrays instead, so everything outside this module only uses
the fields that :class:`SimState` names.
"""

from __future__ import annotations

from typing import Protocol

import mujoco
import numpy as np

#: MjData fields the environment reads or writes.
STATE_FIELDS = ("qpos", "qvel", "qacc", "act", "ctrl", "site_xpos", "sensordata", "mocap_pos")


class SimState(Protocol):
    qpos: np.ndarray
    qvel: np.ndarray
    qacc: np.ndarray
    act: np.ndarray
    ctrl: np.ndarray
    site_xpos: np.ndarray
    sensordata: np.ndarray
    mocap_pos: np.ndarray


class Physics(Protocol):
    """How an environment advances and refreshes its simulation."""

    state: SimState

    def reset(self) -> None:
        """Return to the model's defaults; the caller then writes the initial state."""

    def forward(self) -> None:
        """Recompute derived quantities (positions, sensors) after the state was written."""

    def step(self, nstep: int) -> None: ...

    def render_data(self) -> mujoco.MjData:
        """A full MjData of the current state, for rendering."""


class DataPhysics:
    """Physics on one MjData, stepped in this thread."""

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self.data = mujoco.MjData(model)
        self.state: SimState = self.data

    def reset(self) -> None:
        mujoco.mj_resetData(self.model, self.data)

    def forward(self) -> None:
        mujoco.mj_forward(self.model, self.data)

    def step(self, nstep: int) -> None:
        mujoco.mj_step(self.model, self.data, nstep=nstep)

    def render_data(self) -> mujoco.MjData:
        return self.data
