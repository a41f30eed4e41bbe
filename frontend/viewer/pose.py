"""Puts one stored frame into MuJoCo: the pose from qpos, the target where and as large as it was, muscle paths."""

from __future__ import annotations

import mujoco
import numpy as np

from frontend.viewer.replay import Trajectories

#: The task's target: a geom of this name (under the task's prefix) on a mocap body, as `sim.tasks` builds it.
TARGET_NAME = "target"
#: Where the arm's names live in the compiled scene (`sim.scene.BODY_PREFIX`).
BODY_PREFIX = "user/"
#: ``mjData.wrap_obj`` marks a pulley, which breaks a tendon's path, with this value.
_PULLEY = -2


def find_target_geom(model: mujoco.MjModel) -> int | None:
    """The id of the task's target geom (on a mocap body), or None when the scene has none."""
    for geom_id in range(model.ngeom):
        name = model.geom(geom_id).name
        if (name == TARGET_NAME or name.endswith("/" + TARGET_NAME)) and model.body_mocapid[
            model.geom_bodyid[geom_id]
        ] >= 0:
            return geom_id
    return None


class ReplayPose:
    """Applies frames of ``trajectories`` to ``model`` and a `mujoco.MjData` of it."""

    def __init__(self, model: mujoco.MjModel, trajectories: Trajectories):
        if trajectories.qpos.shape[1] != model.nq:
            raise ValueError(f"the trajectories hold {trajectories.qpos.shape[1]} qpos values, the model {model.nq}")
        self.model = model
        self.data = mujoco.MjData(model)
        self.trajectories = trajectories
        self.target_geom = find_target_geom(model)
        self._target_mocap = (
            None if self.target_geom is None else int(model.body_mocapid[model.geom_bodyid[self.target_geom]])
        )
        # The tendon each stored muscle pulls on, by position in trajectories.muscle_names; -1 if none.
        tendons = []
        for name in trajectories.muscle_names:
            actuator = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, BODY_PREFIX + name)
            transmits_by_tendon = actuator >= 0 and model.actuator_trntype[actuator] == mujoco.mjtTrn.mjTRN_TENDON
            tendons.append(int(model.actuator_trnid[actuator, 0]) if transmits_by_tendon else -1)
        self.muscle_tendons = np.array(tendons, dtype=np.int64)

    def apply(self, frame: int) -> None:
        """Pose the model as at ``frame``: joints, target position and radius; then compute positions and paths."""
        t = self.trajectories
        self.data.qpos[:] = t.qpos[frame]
        if self.target_geom is not None and self._target_mocap is not None:
            self.data.mocap_pos[self._target_mocap] = t.target_m[frame]
            self.model.geom_size[self.target_geom, 0] = t.target_radius_m[frame]
        mujoco.mj_fwdPosition(self.model, self.data)

    def muscle_paths(self) -> tuple[np.ndarray, np.ndarray]:
        """The muscles' tendon paths at the applied frame: line segments ``(K, 2, 3)`` and each one's muscle index."""
        # The bindings shape these (nwrap, 2) and (nwrap, 6); ten_wrapadr indexes the flat points.
        all_points = self.data.wrap_xpos.reshape(-1, 3)
        all_kinds = self.data.wrap_obj.reshape(-1)
        segments, owners = [], []
        for muscle, tendon in enumerate(self.muscle_tendons):
            if tendon < 0:
                continue
            start, count = int(self.data.ten_wrapadr[tendon]), int(self.data.ten_wrapnum[tendon])
            points, kinds = all_points[start : start + count], all_kinds[start : start + count]
            for i in range(count - 1):
                if kinds[i] != _PULLEY and kinds[i + 1] != _PULLEY:
                    segments.append((points[i], points[i + 1]))
                    owners.append(muscle)
        if not segments:
            return np.zeros((0, 2, 3), dtype=np.float32), np.zeros(0, dtype=np.int64)
        return np.array(segments, dtype=np.float32), np.array(owners, dtype=np.int64)
