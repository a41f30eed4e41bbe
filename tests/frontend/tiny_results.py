"""A results folder as `sim.evaluation` writes it, for a tiny scene: fast to load, with known values. Its files
have the pointing task's columns and arrays, read from the results schema (`sim.results`) rather than restated."""

from __future__ import annotations

import csv
from pathlib import Path

import mujoco
import numpy as np

from sim.results import MODEL, TRAJECTORIES, TRIALS
from sim.tasks import task_entry

#: An arm of two links with one muscle across the elbow, a mocap target and an eye, named as `sim` names them.
TINY_SCENE = """<mujoco model="tiny">
  <worldbody>
    <camera name="eye" pos="-0.3 0 1.4" xyaxes="0 -1 0 0.4 0 1"/>
    <body name="user/upper" pos="0 0 1">
      <joint name="user/shoulder" type="hinge" axis="0 1 0"/>
      <geom name="user/upper" type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
      <site name="user/origin" pos="0.1 0 0.04"/>
      <body name="user/fore" pos="0.3 0 0">
        <joint name="user/elbow" type="hinge" axis="0 1 0"/>
        <geom name="user/fore" type="capsule" fromto="0 0 0 0.25 0 0" size="0.025"/>
        <site name="user/insertion" pos="0.05 0 0.03"/>
      </body>
    </body>
    <body name="pointing/target" mocap="true" pos="0.5 0 1">
      <geom name="pointing/target" type="sphere" size="0.05" group="2" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <tendon>
    <spatial name="user/BIC_tendon"><site site="user/origin"/><site site="user/insertion"/></spatial>
  </tendon>
  <actuator><muscle name="user/BIC" tendon="user/BIC_tendon"/></actuator>
</mujoco>
"""
#: Two episodes of two trials of five steps at 10 Hz; a trial's first step repeats its predecessor's time.
EPISODE = np.repeat([0, 1], 10)
TRIAL = np.tile(np.repeat([0, 1], 5), 2)
TIME_S = np.tile([0.0, 0.1, 0.2, 0.3, 0.4, 0.4, 0.5, 0.6, 0.7, 0.8], 2)


def tiny_trajectories() -> dict[str, np.ndarray]:
    steps = len(EPISODE)
    angles = np.linspace(0.0, 1.0, steps, dtype=np.float32)
    targets = np.where(TRIAL[:, None] == 0, [0.5, 0.1, 1.0], [0.5, -0.1, 1.1]).astype(np.float32)
    arrays = {
        "episode": EPISODE.astype(np.int32),
        "trial": TRIAL.astype(np.int32),
        "time_s": TIME_S.astype(np.float32),
        "qpos": np.stack([-angles, angles], axis=1),
        "joint_angles_rad": np.stack([-angles, angles], axis=1),
        "fingertip_m": np.stack([np.full(steps, 0.5), np.linspace(-0.1, 0.1, steps), np.ones(steps)], axis=1),
        "fingertip_velocity_m_per_s": np.zeros((steps, 3), dtype=np.float32),
        "activation": np.linspace(0.0, 1.0, steps, dtype=np.float32)[:, None],
        "target_m": targets,
        "target_radius_m": np.where(TRIAL == 0, 0.05, 0.08).astype(np.float32),
        "joint_names": np.array(["shoulder", "elbow"]),
        "muscle_names": np.array(["BIC"]),
    }
    assert set(arrays) == set(task_entry("pointing").results.trajectories)
    return arrays


#: Two trials of episode 0: a hit in 0.35 s and a miss, with the pointing columns the replay does not show zero.
TRIALS_SHOWN = [{"episode": 0, "trial": 0, "hit": 1, "movement_time_s": 0.35},
                {"episode": 0, "trial": 1, "hit": 0, "movement_time_s": 4.0}]  # fmt: skip


def write_trials(path: Path) -> None:
    columns = task_entry("pointing").results.trial_columns
    with open(path, "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=columns, restval=0)
        writer.writeheader()
        writer.writerows(TRIALS_SHOWN)


def write_tiny_results(folder: Path) -> Path:
    """A results folder as `sim.evaluation` writes it, for the tiny scene."""
    folder.mkdir(parents=True, exist_ok=True)
    mujoco.mj_saveModel(mujoco.MjModel.from_xml_string(TINY_SCENE), str(folder / MODEL))
    np.savez_compressed(folder / TRAJECTORIES, **tiny_trajectories())
    write_trials(folder / TRIALS)
    return folder
