"""A stable-baselines3 VecEnv that steps all its simulations at once on MuJoCo's thread pool.

Each sub-environment is an ordinary :class:`sim.env.SimUserEnv`, but its state lives in a row
of one persistent ``mujoco.batch.Batch``. Actions, tasks, rewards and observations run per
environment in Python; the physics of all environments runs in one ``Batch.step`` call with the
GIL released, on every core. Results are bit-identical to stepping the environments one by one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, cast

import mujoco
import mujoco.batch
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvObs, VecEnvStepReturn

from sim.body import MUSCLES
from sim.env import SimUserEnv
from sim.perception import Vision
from sim.physics import STATE_FIELDS, SimState


class _Row:
    """One simulation's views into the batch's bound arrays; writes go straight to its state."""

    def __init__(self, bound: dict[str, np.ndarray], index: int):
        for field, array in bound.items():
            setattr(self, field, array[index])


class BatchRowPhysics:
    """Physics of simulation ``index`` of a shared batch."""

    def __init__(self, batch: mujoco.batch.Batch, bound: dict[str, np.ndarray], index: int, model: mujoco.MjModel):
        self._batch = batch
        self._ids = np.array([index])
        self._index = index
        self._bound = bound
        self.state = cast(SimState, _Row(bound, index))
        self._render_data = mujoco.MjData(model)

    def reset(self) -> None:
        self._batch.reset(self._ids, stage=mujoco.mjtStage.mjSTAGE_NONE)

    def forward(self) -> None:
        self._batch.forward(self._ids)

    def step(self, nstep: int) -> None:
        self._batch.step(self._ids, nstep=nstep)

    def render_data(self) -> mujoco.MjData:
        return self._batch.get_data(self._index, self._render_data)


class BatchVecEnv(VecEnv):
    """``n`` environments from ``env_fn``, stepped together on ``nthread`` threads (0: all cores)."""

    def __init__(self, env_fns: Sequence[Callable[[], SimUserEnv]], nthread: int = 0, share_eye: bool = True):
        self.envs = [fn() for fn in env_fns]
        first = self.envs[0]
        for env in self.envs:
            if env.substeps != first.substeps or env.model.nq != first.model.nq:
                raise ValueError("all environments of a BatchVecEnv need the same model layout and action rate")
        if share_eye:
            # One GL context draws every environment's eye (see `simuser bench`: it saves the context switches).
            # Each camera (the eye, the fovea) has its own.
            for key in {p.key for p in first.perceptions if isinstance(p, Vision)}:
                eyes = [next((p for p in env.perceptions if isinstance(p, Vision) and p.key == key), None)
                        for env in self.envs]  # fmt: skip
                for eye in eyes[1:]:
                    if eye is not None and eyes[0] is not None and eye.config == eyes[0].config:
                        eye.share_eye(eyes[0])
        super().__init__(len(self.envs), first.observation_space, first.action_space)
        self.batch = mujoco.batch.Batch(first.model, nsim=len(self.envs), nthread=nthread, persistent=True)
        # Each simulation runs on its environment's own model, which its task edits.
        self.batch.set_models([env.model for env in self.envs])
        bound = {field: self.batch.bind(field) for field in STATE_FIELDS}
        for index, env in enumerate(self.envs):
            env.physics = BatchRowPhysics(self.batch, bound, index, env.model)
        observation_space = first.observation_space
        assert isinstance(observation_space, spaces.Dict)
        self._obs = {
            key: np.zeros((self.num_envs, *space.shape), dtype=np.float32)
            for key, space in observation_space.spaces.items()
            if space.shape is not None
        }
        self._actions = np.zeros((self.num_envs, len(MUSCLES)), dtype=np.float32)

    def _store(self, index: int, obs: dict[str, np.ndarray]) -> None:
        for key, value in obs.items():
            self._obs[key][index] = value

    def _copy_obs(self) -> VecEnvObs:
        return {key: value.copy() for key, value in self._obs.items()}

    def reset(self) -> VecEnvObs:
        for index, env in enumerate(self.envs):
            obs, info = env.reset(
                seed=self._seeds[index], **({"options": self._options[index]} if self._options[index] else {})
            )
            self.reset_infos[index] = info
            self._store(index, obs)
        self._reset_seeds()
        self._reset_options()
        return self._copy_obs()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        efforts = [env.apply_action(action) for env, action in zip(self.envs, self._actions, strict=True)]
        self.batch.step(nstep=self.envs[0].substeps)
        rewards = np.zeros(self.num_envs, dtype=np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict[str, Any]] = []
        for index, env in enumerate(self.envs):
            obs, reward, terminated, truncated, info = env.finish_step(efforts[index])
            rewards[index], dones[index] = reward, terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            if dones[index]:
                info["terminal_observation"] = obs
                obs, self.reset_infos[index] = env.reset()
            self._store(index, obs)
            infos.append(info)
        return self._copy_obs(), rewards, dones, infos

    def close(self) -> None:
        # The first environment's eye may draw for the others: it closes last.
        for env in reversed(self.envs):
            env.close()

    def _targets(self, indices) -> list[SimUserEnv]:
        return [self.envs[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(env, attr_name) for env in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        for env in self._targets(indices):
            setattr(env, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return [getattr(env, method_name)(*method_args, **method_kwargs) for env in self._targets(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [isinstance(env, wrapper_class) for env in self._targets(indices)]
