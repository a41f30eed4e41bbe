"""Can the fingertip pad reach behind the thumb stick's knob (to push it forward) and in front of it (to pull it
back), and how far from the posture the shipped remote-driving user works the knob in?

For each stick placement: the nearest posture to the user's hover posture (seed 1000's episodes: upper arm
hanging, shoulder elevation at its lower limit 0, elbow at 1.6 rad) that puts the pad's centre just off the
knob's surface behind / in front of its centre (L-BFGS over the five independent joints within their ranges,
joint couplings applied, from the hover posture, with a small pull towards it), and with --anywhere also the best
of 40 random starts (any posture at all).

    python experiments/2026-12-21/stick_postures.py [--anywhere]
"""

import sys

import mujoco
import numpy as np
from scipy.optimize import minimize

from sim.assets import gamepad
from sim.body import BodyConfig
from sim.env import SimUserEnv
from sim.tasks.remote_driving.task import RemoteDrivingConfig

HOVER = np.array([0.03, 0.0, -0.07, 1.60, 0.03])
"""elv_angle, shoulder_elv, shoulder_rot, elbow_flexion, pro_sup (rad), from the shipped user's trajectories."""
GAP = gamepad.KNOB_RADIUS_M + BodyConfig().fingertip_radius_m + 0.002


def probe(forward: float, up: float, anywhere: bool) -> str:
    config = RemoteDrivingConfig(stick_offset_forward_m=forward, stick_offset_up_m=up)
    env = SimUserEnv("remote_driving", config, vision=False, target=True)
    env.reset(seed=0)
    model, data = env.model, mujoco.MjData(env.model)
    addresses = [joint.qposadr[0] for joint in env._independent]
    bounds = [tuple(model.jnt_range[joint.id]) for joint in env._independent]

    def fingertip(q: np.ndarray) -> np.ndarray:
        data.qpos[:] = model.qpos0
        data.qpos[addresses] = q
        for dependent, independent, poly in env._couplings:
            x = data.qpos[independent] - model.qpos0[independent]
            data.qpos[dependent] = model.qpos0[dependent] + np.polynomial.polynomial.polyval(x, poly)
        mujoco.mj_kinematics(model, data)
        return data.site_xpos[env._fingertip].copy()

    def cost(q: np.ndarray, goal: np.ndarray, pull: float) -> float:
        return 1e4 * float(np.sum((fingertip(q) - goal) ** 2)) + pull * float(np.sum((q - HOVER) ** 2))

    def solve(start: np.ndarray, goal: np.ndarray, pull: float):
        return minimize(cost, start, args=(goal, pull), bounds=bounds, method="L-BFGS-B")

    knob = env.task.target_position.copy()
    found = []
    for side, offset in (("behind", -GAP), ("in front", GAP)):
        goal = knob + np.array([offset, 0.0, 0.0])
        near = solve(HOVER, goal, 0.01).x
        miss = 100 * np.linalg.norm(fingertip(near) - goal)
        line = f"{side}: nearest misses by {miss:.1f} cm at {np.round(near, 2).tolist()}"
        if anywhere:
            rng = np.random.default_rng(0)
            starts = [np.array([rng.uniform(*b) for b in bounds]) for _ in range(40)]
            best = min((solve(q0, goal, 0.0) for q0 in starts), key=lambda result: result.fun).x
            line += (
                f"; any posture: {100 * np.linalg.norm(fingertip(best) - goal):.1f} cm at {np.round(best, 2).tolist()}"
            )
        found.append(line)
    env.close()
    return f"stick {forward:.2f} m ahead, {up:+.2f} m up: " + " | ".join(found)


def main(anywhere: bool) -> None:
    for forward, up in [(0.40, -0.30), (0.45, -0.30), (0.50, -0.30), (0.40, -0.25), (0.45, -0.25)]:
        print(probe(forward, up, anywhere))


if __name__ == "__main__":
    main("--anywhere" in sys.argv[1:])
