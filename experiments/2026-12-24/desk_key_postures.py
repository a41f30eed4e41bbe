"""Postures that put the fingertip on a point, and whether the muscles can hold them there (session 22).

    .venv/bin/python experiments/2026-12-24/desk_key_postures.py [--target 0.367 -0.15 -0.266] [--hold]

The point is given forward, left, up from the right shoulder in metres (default: the middle key of the desk
panel's nearest row). Inverse kinematics: ``scipy.optimize.least_squares`` over the five joints within their
ranges, the MoBL couplings applied, from 40 random starts; prints each solution's angles in degrees. With
``--hold``: for up to ten solutions, constant excitations of the 26 muscles (``least_squares`` within [0, 1])
that keep the fingertip there for 0.6 s from rest in that posture; prints the drift at the end and the largest.
With ``--from-rest`` as well (session 23): the same constant excitations applied for 1.5 s to the arm at the
episodes' start (hanging, at rest); prints where the fingertip ends relative to the point: whether the posture
is an equilibrium the muscles reach from rest under one constant command, as a persistent exploration would
try, or only one they keep once there.
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np
from scipy.optimize import least_squares

from sim.body import BodyConfig, landmarks
from sim.env import SimUserEnv


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", type=float, nargs=3, default=[0.367, -0.15, -0.266])
    parser.add_argument("--hold", action="store_true")
    parser.add_argument("--from-rest", action="store_true")
    args = parser.parse_args()
    env = SimUserEnv(vision=False)
    env.reset(seed=0)
    model, data = env.model, mujoco.MjData(env.model)
    rest_qpos = env.physics.state.qpos.copy()
    shoulder = landmarks(BodyConfig()).shoulder
    joints = env._independent
    low = np.array([model.jnt_range[j.id][0] for j in joints])
    high = np.array([model.jnt_range[j.id][1] for j in joints])
    target = np.array(args.target)

    def pose(angles: np.ndarray) -> None:
        data.qpos[:] = model.qpos0
        data.qvel[:] = 0
        data.act[:] = 0
        for joint, angle in zip(joints, angles, strict=True):
            data.qpos[joint.qposadr[0]] = angle
        for dependent, independent, poly in env._couplings:
            offset = data.qpos[independent] - model.qpos0[independent]
            data.qpos[dependent] = model.qpos0[dependent] + np.polynomial.polynomial.polyval(offset, poly)

    def reach_error(angles: np.ndarray) -> np.ndarray:
        pose(angles)
        mujoco.mj_kinematics(model, data)
        return data.site_xpos[env._fingertip] - shoulder - target

    def drift(excitation: np.ndarray, angles: np.ndarray) -> np.ndarray:
        pose(angles)
        data.act[env._act] = excitation
        data.ctrl[env._ctrl] = excitation
        mujoco.mj_forward(model, data)
        errors = []
        for step in range(int(0.6 / model.opt.timestep)):
            mujoco.mj_step(model, data)
            if step % 25 == 24:
                errors.append(data.site_xpos[env._fingertip] - shoulder - target)
        return np.concatenate(errors)

    def from_rest(excitation: np.ndarray) -> np.ndarray:
        data.qpos[:], data.qvel[:], data.act[:] = rest_qpos, 0, 0
        data.ctrl[env._ctrl] = excitation
        for _ in range(int(1.5 / model.opt.timestep)):
            mujoco.mj_step(model, data)
        return data.site_xpos[env._fingertip] - shoulder - target

    rng = np.random.default_rng(0)
    solutions = []
    for _ in range(40):
        fit = least_squares(reach_error, rng.uniform(low, high), bounds=(low, high))
        if np.linalg.norm(fit.fun) < 0.003:
            solutions.append(fit.x)
    print(f"{len(solutions)} of 40 starts reach {target.tolist()}")
    for angles in solutions[:10] if args.hold else solutions:
        line = f"plane, elevation, rotation, elbow, pronation (deg): {np.round(np.degrees(angles)).tolist()}"
        if args.hold:
            fit = least_squares(lambda u, q=angles: drift(u, q), np.full(len(env._ctrl), 0.1), bounds=(0, 1),
                                max_nfev=30, diff_step=0.02)  # fmt: skip
            path = drift(fit.x, angles).reshape(-1, 3)
            final, largest = np.linalg.norm(path[-1]), np.linalg.norm(path, axis=1).max()
            line += f"; held: drift {final:.3f} m at 0.6 s, at most {largest:.3f} m"
            if args.from_rest:
                line += f"; from rest the fingertip ends {np.round(from_rest(fit.x) * 100, 1).tolist()} cm off"
        print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
