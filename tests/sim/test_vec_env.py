import numpy as np
import pytest

from sim.env import SimUserEnv
from sim.perception import Vision
from sim.vec_env import BatchVecEnv


@pytest.mark.parametrize("vision", [False, True])
def test_batched_envs_match_single_envs_stepped_in_a_loop(vision):
    n, steps = 3, 120 if not vision else 30
    vec = BatchVecEnv([lambda: SimUserEnv(vision=vision) for _ in range(n)])
    if vision:
        # One renderer (one GL context) draws every environment's eye; the images are those of separate eyes.
        eyes = [p for env in vec.envs for p in env.perceptions if isinstance(p, Vision)]
        assert len(eyes) == n and len({id(eye.renderer()) for eye in eyes}) == 1
    vec.seed(40)
    vec_obs = vec.reset()
    if vision:
        # The eyes that share never made a GL context of their own.
        assert sum(eye._renderer is not None for eye in eyes) == 1
    singles = [SimUserEnv(vision=vision) for _ in range(n)]
    single_obs = [env.reset(seed=40 + i)[0] for i, env in enumerate(singles)]
    for i in range(n):
        for key in single_obs[i]:
            np.testing.assert_array_equal(vec_obs[key][i], single_obs[i][key])
    rng = np.random.default_rng(0)
    for _ in range(steps):
        actions = rng.uniform(-1, 1, (n, 26)).astype(np.float32)
        vec_obs, rewards, dones, _ = vec.step(actions)
        for i, env in enumerate(singles):
            obs, reward, terminated, truncated, _ = env.step(actions[i])
            assert rewards[i] == np.float32(reward)
            assert dones[i] == (terminated or truncated)
            if terminated:
                obs, _ = env.reset()
            for key in obs:
                np.testing.assert_array_equal(vec_obs[key][i], obs[key])
    vec.close()


def test_done_envs_reset_and_keep_their_terminal_observation():
    env_fn = lambda: SimUserEnv(vision=False)  # noqa: E731
    vec = BatchVecEnv([env_fn, env_fn])
    vec.seed(0)
    vec.reset()
    env = vec.envs[0]
    task = env.task
    # Finish env 0's episode: last target, put around the fingertip, dwell time already reached.
    task._targets_done = task.config.targets_per_episode - 1
    task.target_position = env.physics.state.site_xpos[env._fingertip].copy()
    task.target_radius_m = 0.2
    task._inside_s = task.config.dwell_time_s
    _, _, dones, infos = vec.step(np.zeros((2, 26), dtype=np.float32))
    assert dones.tolist() == [True, False]
    assert "terminal_observation" in infos[0] and "terminal_observation" not in infos[1]
    assert vec.envs[0].task._targets_done == 0  # reset happened
    assert infos[0]["TimeLimit.truncated"] is False
