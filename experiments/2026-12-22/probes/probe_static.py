# Can the arm hold still with a constant command? At postures where precise3's fingertip is inside a target, solve
# for the activations that make every joint's acceleration zero at rest (least squares, activations in [0, 1], a
# pull towards a common co-contraction level c), then hold that command constant for 1 s and measure the drift.
#     .venv/bin/python experiments/2026-12-22/probes/probe_static.py experiments/2026-12-21/precise3
import sys

import mujoco
import numpy as np
from common import mean_action, user_on_reachable_targets
from scipy.optimize import lsq_linear

u, env = user_on_reachable_targets(sys.argv[1])
base = env.unwrapped
m = base.model
ctrl, actadr, tip = base._ctrl, base._act, base._fingertip
obs, _ = env.reset(seed=8888)
postures = []
for t in range(3000):
    mu = mean_action(u, obs)
    obs, r, term, trunc, info = env.step(np.clip(mu, -1, 1))
    if info["inside_target"] and len(postures) < 10 and t % 9 == 0:
        d = base.physics.state
        postures.append((d.qpos.copy(), d.act.copy()))
    if term or trunc:
        obs, _ = env.reset()
d = mujoco.MjData(m)
dofs = [j.dofadr[0] for j in base._independent]


def qacc(qpos, act):
    d.qpos[:] = qpos
    d.qvel[:] = 0
    d.act[:] = 0
    d.act[actadr] = act
    d.ctrl[:] = 0
    d.ctrl[ctrl] = act
    mujoco.mj_forward(m, d)
    return d.qacc[dofs].copy()


for c, lam in [(0.0, 1e-9), (0.2, 1e-7), (0.4, 1e-7), (0.6, 1e-7)]:
    drifts, resid = [], []
    for qpos, _act in postures:
        a0 = qacc(qpos, np.zeros(len(ctrl)))
        A = np.stack([qacc(qpos, np.eye(len(ctrl))[i]) - a0 for i in range(len(ctrl))], 1)
        scale = 1.0 / max(np.abs(A).max(), 1e-9)
        M = np.vstack([A * scale, np.sqrt(lam) * np.eye(len(ctrl))])
        b = np.r_[-a0 * scale, np.sqrt(lam) * np.full(len(ctrl), c)]
        sol = lsq_linear(M, b, bounds=(0, 1)).x
        resid.append(np.abs(qacc(qpos, sol)).max())
        qacc(qpos, sol)
        start = d.site_xpos[tip].copy()
        path = []
        for k in range(500):  # 1 s at 500 Hz, command held
            d.ctrl[ctrl] = sol
            mujoco.mj_step(m, d)
            if k in (99, 249, 499):
                path.append(np.linalg.norm(d.site_xpos[tip] - start) * 100)
        drifts.append(path)
    dr = np.array(drifts)
    print(
        f"c={c} lam={lam}: residual |qacc| median {np.median(resid):.3g}; drift cm at 0.2/0.5/1 s "
        f"median {np.round(np.median(dr, 0), 2)} max {np.round(dr.max(0), 2)}"
    )
