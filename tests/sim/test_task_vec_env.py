"""The tasks beyond pointing in the batched VecEnv: the same results as single envs in a loop,
time limits included."""

import numpy as np
import pytest

from sim.env import SimUserEnv
from sim.tasks.choice_reaction import ChoiceReactionConfig
from sim.tasks.remote_driving import RemoteDrivingConfig
from sim.tasks.tracking import TrackingConfig
from sim.vec_env import BatchVecEnv

SHORT = {
    "tracking": TrackingConfig(episode_s=1.0),
    "remote_driving": RemoteDrivingConfig(episode_s=1.0),
    "choice_reaction": ChoiceReactionConfig(trial_timeout_s=0.5, stimuli_per_episode=2),
}


@pytest.mark.parametrize("task", sorted(SHORT))
def test_batched_envs_match_single_envs_stepped_in_a_loop(task):
    n, steps = 2, 45

    def make():
        return SimUserEnv(task=task, task_config=SHORT[task], vision=False, target=True, tactile=True)

    vec = BatchVecEnv([make for _ in range(n)])
    vec.seed(7)
    vec_obs = vec.reset()
    singles = [make() for _ in range(n)]
    for i, env in enumerate(singles):
        obs, _ = env.reset(seed=7 + i)
        for key in obs:
            np.testing.assert_array_equal(vec_obs[key][i], obs[key])
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(steps):
        actions = rng.uniform(-1, 1, (n, 26)).astype(np.float32)
        vec_obs, rewards, dones, infos = vec.step(actions)
        for i, env in enumerate(singles):
            obs, reward, terminated, truncated, _ = env.step(actions[i])
            assert rewards[i] == np.float32(reward)
            assert dones[i] == (terminated or truncated)
            assert infos[i]["TimeLimit.truncated"] == (truncated and not terminated)
            if terminated or truncated:
                ended += 1
                obs, _ = env.reset()
            for key in obs:
                np.testing.assert_array_equal(vec_obs[key][i], obs[key])
    assert ended >= n
    vec.close()
