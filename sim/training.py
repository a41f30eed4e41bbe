"""Training a simulated user with stable-baselines3 PPO.

``train(config, run_dir)`` writes into ``run_dir``:

- ``config.toml`` (the resolved config) and ``run.json`` (seed, library versions, start time);
- ``checkpoints/step_<N>.zip`` with the policy and optimiser, and ``vecnormalize_<N>.pkl``;
- ``metrics.jsonl``: one line per rollout (step, episode return, success rate, episode length,
  steps/s and the current curriculum parameters);
- ``policy.zip`` and ``vecnormalize.pkl`` when training finishes.

Extension happens through callbacks only, each a small stable-baselines3 callback composed in a
``CallbackList``: the curriculum, the exploration ceiling, the value function's warm-up, the episode
statistics, the metrics log with the progress hooks, checkpoints and the cooperative stop flag.
Starting from a trained user's weights (``init_from``) is :mod:`sim.transfer`'s.
"""

from __future__ import annotations

import importlib.util
import itertools
import json
import math
import os
import platform
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.policies import MultiInputActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize
from torch import nn

from sim.config import CnnHead, ConfigError, RunConfig, StartPostureSettings, dump_config
from sim.env import SimUserEnv
from sim.files import write_atomic
from sim.perception import IMAGE_KEYS, Proprioception
from sim.start_user import resolve_start_user
from sim.tasks import task_entry
from sim.tasks.base import EpisodeTrials, TrialEvents
from sim.transfer import initialise_from
from sim.user import CHECKPOINTS, FINAL_NORMALIZATION, FINAL_POLICY, latest_checkpoint
from sim.vec_env import BatchVecEnv

METRICS = "metrics.jsonl"


# -- environments ----------------------------------------------------------------------------
def make_env(
    config: RunConfig, action_rate_hz: float | None = None, task_params: dict | None = None, *, training: bool = False
) -> SimUserEnv:
    """The run's environment; ``training``: with its training-only start postures (evaluations start at rest)."""
    perception = config.perception
    start = config.training.start_posture
    return SimUserEnv(
        task=config.task,
        task_config=config.task_config(task_params),
        vision=perception.vision if perception.vision is not None else False,
        fovea=perception.fovea,
        proprioception=perception.proprioception,
        tactile=perception.tactile,
        target=perception.target,
        target_relative_to=perception.target_relative_to,
        target_fine_scale_m=perception.target_fine_scale_m,
        stateful=perception.stateful,
        control=config.control,
        action_rate_hz=action_rate_hz or config.action_rate_hz,
        start_posture_share=start.share if training else 0.0,
        start_posture_range_rad=start.ranges_rad(),
        start_posture_toward_rest=start.toward_rest[0] if training else 0.0,
    )


def make_vec_env(config: RunConfig, n_envs: int | None = None, threads: int = 0) -> BatchVecEnv:
    """The run's vectorised env, its physics on ``threads`` threads (0: all CPUs)."""
    params = {**config.task_params, **Curriculum(config.curriculum).params_at(0)}
    envs = [lambda: make_env(config, task_params=params, training=True) for _ in range(n_envs or config.ppo.n_envs)]
    vec = BatchVecEnv(envs, nthread=threads)
    vec.seed(config.training.seed)
    return vec


# -- policy ----------------------------------------------------------------------------------
class SimUserExtractor(BaseFeaturesExtractor):
    """A small CNN for each image (``vision``, and ``fovea`` if there is one) and an MLP for every vector
    observation, concatenated. ``cnn_head`` says how each CNN's last feature maps become its features
    (``ppo.cnn_head``)."""

    def __init__(
        self,
        observation_space: spaces.Dict,
        vector_features: int = 128,
        cnn_features: int = 128,
        cnn_head: CnnHead = "flatten",
        channels_last: bool = True,
    ):
        """``channels_last``: hand the CNNs their images in that memory layout, in which a gradient step on a
        CPU takes about a quarter less time (``simuser bench``: ``cnn_gradient_steps_per_s``); the values are
        the same."""
        shapes = {key: tuple(space.shape or ()) for key, space in observation_space.spaces.items()}
        vector_keys = [key for key in shapes if key not in IMAGE_KEYS]
        vector_size = sum(int(np.prod(shapes[key])) for key in vector_keys)
        images = [key for key in IMAGE_KEYS if key in shapes]
        super().__init__(observation_space, features_dim=vector_features + cnn_features * len(images))
        self.vector_keys = vector_keys
        self._image_layout = torch.channels_last if channels_last else torch.contiguous_format
        self.vector = nn.Sequential(nn.Linear(vector_size, vector_features), nn.LeakyReLU())
        # Attributes by name (not a ModuleDict), so that the eye's weights keep the names saved users have.
        self.cnn = _image_encoder(shapes["vision"], cnn_features, cnn_head) if "vision" in shapes else None
        self.fovea_cnn = _image_encoder(shapes["fovea"], cnn_features, cnn_head) if "fovea" in shapes else None

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        vectors = torch.cat([observations[key].flatten(1) for key in self.vector_keys], dim=1)
        features = [self.vector(vectors)]
        if self.cnn is not None:
            features.append(self.cnn(observations["vision"].contiguous(memory_format=self._image_layout)))
        if self.fovea_cnn is not None:
            features.append(self.fovea_cnn(observations["fovea"].contiguous(memory_format=self._image_layout)))
        return torch.cat(features, dim=1)


class SpatialKeypoints(nn.Module):
    """Each feature map as where it is strongest and how strong: the expected image position under its spatial
    softmax (x and y in [-1, 1]), and the map's value averaged with those weights (a spatial soft-argmax, as in
    Levine et al. 2016, "End-to-end training of deep visuomotor policies"). The same weights read a target at
    every place of the image, where a flattened map's linear layer must learn each place from targets seen
    there."""

    def __init__(self, channels: int):
        super().__init__()
        self.log_temperature = nn.Parameter(torch.zeros(channels))

    def forward(self, maps: torch.Tensor) -> torch.Tensor:
        height, width = maps.shape[-2:]
        flat = maps.flatten(2)
        weights = torch.softmax(flat / self.log_temperature.exp()[None, :, None], dim=2)
        ys = torch.linspace(-1.0, 1.0, height, device=maps.device).repeat_interleave(width)
        xs = torch.linspace(-1.0, 1.0, width, device=maps.device).repeat(height)
        return torch.cat([weights @ xs, weights @ ys, (weights * flat).sum(dim=2)], dim=1)


def _image_encoder(shape: tuple[int, ...], features: int, head: CnnHead = "flatten") -> nn.Module:
    """The paper's CNN: three strided convolutions, then (``flatten``) a linear layer on the flattened maps to
    ``features``, or (``keypoints``) one on each map's :class:`SpatialKeypoints`."""
    layers: list[nn.Module] = [
        nn.Conv2d(shape[0], 16, kernel_size=5, stride=2),
        nn.LeakyReLU(),
        nn.Conv2d(16, 32, kernel_size=3, stride=2),
        nn.LeakyReLU(),
        nn.Conv2d(32, 32, kernel_size=3, stride=2),
    ]
    if head == "keypoints":
        conv = nn.Sequential(*layers, SpatialKeypoints(32))
    else:
        conv = nn.Sequential(*layers, nn.LeakyReLU(), nn.Flatten())
    with torch.no_grad():
        flat = conv(torch.zeros(1, *shape)).shape[1]
    return nn.Sequential(conv, nn.Linear(flat, features), nn.LeakyReLU())


def linear_schedule(start: float, end: float) -> Callable[[float], float]:
    """SB3 schedule: ``progress_remaining`` goes from 1 to 0 over the training."""

    def schedule(progress_remaining: float) -> float:
        return end + (start - end) * progress_remaining

    return schedule


class BoundedPPO(PPO):
    """SB3's PPO followed, after each update, by a pass over the rollout that pulls every mean action the env
    would clip back to where the clip begins (``ppo.bound_mean_actions``).

    Actions are clipped to [-1, 1]; under relative control (eq. 2) the excitation, activation + action, is
    clipped to [0, 1] as well, so a muscle at activation a is held by any action in [1 - a, 1] once it is
    on: the bound there is 1 - a (and -a below), read from the activations the state's proprioception
    holds (``activation_columns``; none: [-1, 1]).

    The pass moves only the policy's own layers (``mlp_extractor.policy_net``, ``action_net``), not the
    encoder it shares with the value function, with an Adam optimiser of its own at PPO's current learning
    rate: PPO's gradient for a clipped action is pure noise (the reward does not depend on where beyond the
    clip the sample fell), large when the noise is small, and in PPO's moment estimates it would drown the
    pull. On precise3 it failed: training success fell from 65 % to 0 within 110 k steps, as it did with a
    first version that moved the shared encoder as well (``experiments/2026-12-22``)."""

    def __init__(self, *args: Any, activation_columns: tuple[int, int] | None = None, **kwargs: Any):
        self.activation_columns = activation_columns
        self.beyond_bound: float | None = None
        """Share of the last rollout's mean actions beyond their bound, before its pass: for the metrics log."""
        self._bound_optimizer: torch.optim.Optimizer | None = None
        super().__init__(*args, **kwargs)

    def _excluded_save_params(self) -> list[str]:
        # A checkpoint keeps PPO's optimiser; this one's moments start again on resume.
        return [*super()._excluded_save_params(), "_bound_optimizer"]

    def action_bounds(self, observations: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """Per state and action, where the env's clipping begins below and above."""
        if self.activation_columns is None:
            return torch.tensor(-1.0), torch.tensor(1.0)
        obs = {key: value.cpu().numpy() for key, value in observations.items()}
        normalization = self.get_vec_normalize_env()
        raw = cast(dict, normalization.unnormalize_obs(obs) if normalization is not None else obs)
        start, stop = self.activation_columns
        activation = (torch.as_tensor(raw[Proprioception.key][:, start:stop]) + 1.0) / 2.0
        return torch.clamp(-activation, min=-1.0), torch.clamp(1.0 - activation, max=1.0)

    def train(self) -> None:
        super().train()
        if self._bound_optimizer is None:
            own = itertools.chain(
                self.policy.mlp_extractor.policy_net.parameters(), self.policy.action_net.parameters()
            )
            self._bound_optimizer = torch.optim.Adam(own)
        for group in self._bound_optimizer.param_groups:
            group["lr"] = self.lr_schedule(self._current_progress_remaining)
        beyond = []
        for batch in self.rollout_buffer.get(self.batch_size):
            observations = cast(dict[str, torch.Tensor], batch.observations)  # a Dict observation space
            low, high = self.action_bounds(observations)
            mean = cast(torch.distributions.Normal, self.policy.get_distribution(observations).distribution).mean
            excess = torch.relu(mean - high) + torch.relu(low - mean)
            beyond.append(float((excess > 0).float().mean()))
            self._bound_optimizer.zero_grad()
            excess.square().sum(dim=1).mean().backward()
            self._bound_optimizer.step()
        self.beyond_bound = float(np.mean(beyond))


def model_class(config: RunConfig) -> type[PPO]:
    return BoundedPPO if config.ppo.bound_mean_actions else PPO


def _bound_settings(config: RunConfig) -> dict[str, Any]:
    if not config.ppo.bound_mean_actions:
        return {}
    relative = config.control.mode == "relative" and config.perception.proprioception
    return {"activation_columns": Proprioception.ACTIVATIONS if relative else None}


def make_model(config: RunConfig, env: VecEnv, run_dir: Path, policy_kwargs: dict[str, Any] | None = None) -> PPO:
    """PPO with the run's settings; ``policy_kwargs`` replace the network the ``ppo`` settings describe."""
    ppo = config.ppo
    return model_class(config)(
        "MultiInputPolicy",
        env,
        learning_rate=linear_schedule(ppo.learning_rate, ppo.learning_rate_final),
        n_steps=ppo.n_steps,
        batch_size=ppo.batch_size,
        n_epochs=ppo.n_epochs,
        gamma=ppo.gamma,
        gae_lambda=ppo.gae_lambda,
        clip_range=ppo.clip_range,
        ent_coef=ppo.ent_coef,
        vf_coef=ppo.vf_coef,
        max_grad_norm=ppo.max_grad_norm,
        target_kl=ppo.target_kl,
        seed=config.training.seed,
        device="cpu",
        tensorboard_log=str(run_dir / "tensorboard") if config.training.tensorboard else None,
        policy_kwargs=policy_kwargs
        or {
            "features_extractor_class": SimUserExtractor,
            "features_extractor_kwargs": {
                "vector_features": ppo.vector_features,
                "cnn_features": ppo.cnn_features,
                **({"cnn_head": ppo.cnn_head} if ppo.cnn_head != "flatten" else {}),
            },
            "net_arch": {"pi": list(ppo.net_arch), "vf": list(ppo.net_arch)},
            "activation_fn": nn.LeakyReLU,
            "log_std_init": ppo.log_std_init,
        },
        **_bound_settings(config),
    )


# -- curriculum ------------------------------------------------------------------------------
class Curriculum:
    """Task parameters by training step: numbers interpolate linearly between points, other
    values switch at each point; before the first point and after the last they hold."""

    def __init__(self, points):
        self.points = list(points)

    def params_at(self, step: int) -> dict[str, Any]:
        if not self.points:
            return {}
        params: dict[str, Any] = {}
        for name in {name for point in self.points for name in point.task_params}:
            known = [(p.step, p.task_params[name]) for p in self.points if name in p.task_params]
            params[name] = known[0][1]
            for (step0, value0), (step1, value1) in itertools.pairwise(known):
                if step >= step1:
                    params[name] = value1
                elif step > step0:
                    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in (value0, value1))
                    fraction = (step - step0) / (step1 - step0)
                    params[name] = value0 + fraction * (value1 - value0) if numeric else value0
                    break
        return params


# -- callbacks -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Progress:
    steps_done: int
    total_steps: int
    steps_per_s: float
    eta_s: float
    metrics: dict[str, float] = field(default_factory=dict)


ProgressHook = Callable[[Progress], None]


class RolloutStartCallback(BaseCallback):
    """A callback that sets something by the step count at the start of training and of every rollout (so a
    resumed run goes on where it stopped): subclasses say what in :meth:`_apply`."""

    def _apply(self) -> None:
        raise NotImplementedError

    def _on_training_start(self) -> None:
        self._apply()

    def _on_rollout_start(self) -> None:
        self._apply()

    def _on_step(self) -> bool:
        return True


class CurriculumCallback(RolloutStartCallback):
    """Sets the envs' task parameters to the curriculum's at the start of training and of every rollout."""

    def __init__(self, curriculum: Curriculum):
        super().__init__()
        self.curriculum = curriculum
        self.applied_params: dict[str, Any] = {}
        """The task parameters last set, for the metrics log."""

    def _apply(self) -> None:
        params = self.curriculum.params_at(self.num_timesteps)
        if params and params != self.applied_params:
            self.training_env.env_method("update_task_config", **params)
            self.applied_params = params


class StartPostureCallback(RolloutStartCallback):
    """Brings the training episodes' start postures towards rest as ``training.start_posture.toward_rest`` says,
    at the start of training and of every rollout, by the step count (a resumed run goes on where it stopped)."""

    def __init__(self, settings: StartPostureSettings, total_steps: int):
        super().__init__()
        self.settings = settings
        self.total_steps = total_steps
        self.applied: float | None = None
        """The share of the way to rest last set; ``None`` while no episode starts away from rest."""

    def _apply(self) -> None:
        if not self.settings.share:
            return
        share = self.settings.toward_rest_at(self.num_timesteps, self.total_steps)
        if share != self.applied:
            self.training_env.env_method("set_start_posture_toward_rest", share)
            self.applied = share


class ExplorationCallback(RolloutStartCallback):
    """Caps the policy's log standard deviations at the ceiling of ``ppo.log_std_ceiling`` for the current step,
    at the start of training and of every rollout (the noise the rollout then samples with)."""

    def __init__(self, ceiling: tuple[float, ...], total_steps: int):
        super().__init__()
        self.schedule = linear_schedule(*ceiling) if ceiling else None
        self.total_steps = max(total_steps, 1)
        self.applied: float | None = None
        """The ceiling last applied, for the metrics log."""

    def _apply(self) -> None:
        if self.schedule is None:
            return
        self.applied = self.schedule(max(0.0, 1.0 - self.num_timesteps / self.total_steps))
        with torch.no_grad():
            cast(torch.Tensor, self.model.policy.log_std).clamp_(max=self.applied)


class ValueWarmupCallback(BaseCallback):
    """``ppo.value_warmup_steps``: before each update within the warm-up, the policy's own parameters (its
    encoder, shared with the value function, its layers, its noise) take no gradient, so the update moves only
    the value function; after it, everything learns again. By the training's step count, so a resumed run
    continues the same schedule."""

    def __init__(self, steps: int):
        super().__init__()
        self.steps = steps
        self.frozen = False
        """Whether the last update moved the value function alone, for the metrics log."""

    def _policy_parameters(self) -> list[torch.Tensor]:
        policy = cast(MultiInputActorCriticPolicy, self.model.policy)
        return [
            *policy.features_extractor.parameters(),
            *policy.mlp_extractor.policy_net.parameters(),
            *policy.action_net.parameters(),
            cast(torch.Tensor, policy.log_std),
        ]

    def _on_rollout_end(self) -> None:
        frozen = self.num_timesteps <= self.steps
        if frozen != self.frozen:
            for parameter in self._policy_parameters():
                parameter.requires_grad_(not frozen)
            self.frozen = frozen

    def _on_step(self) -> bool:
        return True


class EpisodeStatsCallback(BaseCallback):
    """Return, length and success rate of every finished episode, for whichever callback reports them.

    An episode's success rate is its successes over its trials, counted from the events ``info`` holds that the
    task declares as its trial events (pointing: a hit, or a timeout).
    """

    def __init__(self, trial_events: TrialEvents) -> None:
        super().__init__()
        self.trial_events = trial_events
        self.returns: list[float] = []
        self.lengths: list[int] = []
        self.success_rates: list[float] = []
        self._trials = EpisodeTrials(trial_events, 0)

    def _on_training_start(self) -> None:
        self._trials = EpisodeTrials(self.trial_events, self.training_env.num_envs)

    def _on_step(self) -> bool:
        infos = self.locals["infos"]
        for index, rate in self._trials.step(infos, self.locals["dones"]):
            if "episode" in infos[index]:
                self.returns.append(float(infos[index]["episode"]["r"]))
                self.lengths.append(int(infos[index]["episode"]["l"]))
            if rate is not None:
                self.success_rates.append(rate)
        return True

    def recent(self, episodes: int = 100) -> dict[str, Any]:
        """Means over the last ``episodes`` finished episodes (None before the first), and the episodes so far."""
        recent = slice(-episodes, None)
        return {
            "episode_return": _mean(self.returns[recent]),
            "success_rate": _mean(self.success_rates[recent]),
            "episode_length": _mean(self.lengths[recent]),
            "episodes": len(self.returns),
        }


def _mean(values: list) -> float | None:
    return round(float(np.mean(values)), 4) if values else None


class MetricsCallback(BaseCallback):
    """At every rollout's end, one line of ``metrics.jsonl`` and a :class:`Progress` for each hook."""

    def __init__(
        self,
        run_dir: Path,
        total_steps: int,
        hooks: list[ProgressHook],
        episodes: EpisodeStatsCallback,
        curriculum: CurriculumCallback,
        exploration: ExplorationCallback,
        warmup: ValueWarmupCallback | None = None,
        start_posture: StartPostureCallback | None = None,
    ):
        super().__init__()
        self.exploration = exploration
        self.warmup = warmup
        self.start_posture = start_posture
        self.path = run_dir / METRICS
        self.total_steps = total_steps
        self.hooks = hooks
        self.episodes = episodes
        self.curriculum = curriculum
        # Step and time at the previous rollout's end: the rate between two ends includes the update.
        self._previous_report = (0, time.perf_counter())

    def _on_training_start(self) -> None:
        self._previous_report = (self.num_timesteps, time.perf_counter())

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        start_step, start_time = self._previous_report
        now = time.perf_counter()
        steps_per_s = (self.num_timesteps - start_step) / max(now - start_time, 1e-9)
        self._previous_report = (self.num_timesteps, now)
        metrics: dict[str, Any] = {
            "step": self.num_timesteps,
            "time_s": round(time.time(), 3),
            **self.episodes.recent(),
            "steps_per_s": round(steps_per_s, 1),
            **{f"curriculum_{k}": v for k, v in self.curriculum.applied_params.items()},
        }
        if self.exploration.applied is not None:
            metrics["log_std_ceiling"] = round(self.exploration.applied, 4)
            metrics["log_std_mean"] = round(float(cast(torch.Tensor, self.model.policy.log_std).detach().mean()), 4)
        if self.start_posture is not None and self.start_posture.applied is not None:
            metrics["start_toward_rest"] = round(self.start_posture.applied, 4)
        if self.warmup is not None and self.warmup.frozen:
            metrics["value_only"] = True  # the update after this rollout moves the value function alone
        beyond_bound = getattr(self.model, "beyond_bound", None)
        if beyond_bound is not None:
            metrics["mean_actions_beyond_bound"] = round(beyond_bound, 4)
        with open(self.path, "a") as log:
            log.write(json.dumps(metrics) + "\n")
        # The last rollout may overshoot total_steps (whole rollouts only): nothing is left then.
        eta = max(0, self.total_steps - self.num_timesteps) / steps_per_s if steps_per_s > 0 else math.inf
        progress = Progress(self.num_timesteps, self.total_steps, steps_per_s, eta, metrics)
        for hook in self.hooks:
            hook(progress)


class CheckpointCallback(BaseCallback):
    """A checkpoint (:func:`save_checkpoint`: policy, optimiser and VecNormalize) every ``every_steps`` steps."""

    def __init__(self, run_dir: Path, every_steps: int):
        super().__init__()
        self.run_dir = run_dir
        self.every_steps = every_steps
        self._last_checkpoint = 0

    def _on_training_start(self) -> None:
        self._last_checkpoint = self.num_timesteps

    def _on_step(self) -> bool:
        if self.num_timesteps - self._last_checkpoint >= self.every_steps:
            save_checkpoint(self.model, self.run_dir)
            self._last_checkpoint = self.num_timesteps
        return True


class StopCallback(BaseCallback):
    """Ends training at the next step once ``stop`` is set (by another thread: the worker's cancel).

    :func:`train` writes a checkpoint whenever learning ends, so a stopped training can be resumed.
    """

    def __init__(self, stop: threading.Event):
        super().__init__()
        self.stop = stop
        self.stopped = False
        """True once the flag ended training."""

    def _on_step(self) -> bool:
        if self.stop.is_set():
            self.stopped = True
        return not self.stopped


# -- checkpoints -----------------------------------------------------------------------------
def save_checkpoint(model: BaseAlgorithm, run_dir: Path) -> Path:
    """Policy, optimiser and normalisation state at the model's current step, written atomically."""
    folder = run_dir / CHECKPOINTS
    folder.mkdir(parents=True, exist_ok=True)
    step = model.num_timesteps
    path = folder / f"step_{step}.zip"
    write_atomic(path, lambda tmp: model.save(tmp))
    normalization = model.get_vec_normalize_env()
    if normalization is not None:
        write_atomic(folder / f"vecnormalize_{step}.pkl", lambda tmp: normalization.save(str(tmp)))
    return path


# -- the run ---------------------------------------------------------------------------------
def library_versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for package in ("simuser", "mujoco", "myo-sim", "stable-baselines3", "torch", "gymnasium", "numpy"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = "not installed"
    return versions


def _wrap(vec: VecEnv, config: RunConfig) -> VecNormalize:
    training = config.training
    return VecNormalize(
        VecMonitor(vec),
        norm_obs=training.normalize_observations,
        norm_reward=training.normalize_rewards,
        gamma=config.ppo.gamma,
    )


def open_run(config: RunConfig, run_dir: Path, resume: bool) -> tuple[int, Path] | None:
    """Check that ``run_dir`` may take this run (a new folder, or with ``resume`` one started with this very
    config) and return the checkpoint to resume from, if any."""
    run_dir.mkdir(parents=True, exist_ok=True)
    config_path = run_dir / "config.toml"
    if resume:
        if not config_path.exists():
            raise ConfigError(f"{run_dir} holds no run to resume (no config.toml)")
        if config_path.read_text() != dump_config(config):
            raise ConfigError(f"the config differs from the one {run_dir} was started with; resume with that one")
        return latest_checkpoint(run_dir)
    if config_path.exists():
        raise ConfigError(f"{run_dir} already holds a run; pass --resume to continue it or choose another --out")
    return None


def record_run(config: RunConfig, run_dir: Path, **details: Any) -> None:
    """Write the resolved ``config.toml`` and ``run.json`` (seed, library versions, start time, ``details``)."""
    (run_dir / "config.toml").write_text(dump_config(config))
    run_info = {"seed": config.training.seed, "versions": library_versions(), "started": time.time(), **details}
    (run_dir / "run.json").write_text(json.dumps(run_info, indent=2) + "\n")


@dataclass(frozen=True)
class TrainResult:
    steps_done: int
    stopped: bool
    """True when the stop flag ended training early (a checkpoint was written)."""
    wall_time_s: float
    policy: Path | None


def train(
    config: RunConfig,
    run_dir: Path,
    *,
    resume: bool = False,
    hooks: list[ProgressHook] | None = None,
    stop: threading.Event | None = None,
    threads: int | None = None,
    init_folder: Path | None = None,
) -> TrainResult:
    """Train (or, with ``resume``, continue from the last checkpoint) until ``total_steps``.

    ``init_folder`` is where the user ``training.init_from`` names lies, for callers that name users
    by reference (the platform's ``shipped:<name>`` or a job id); the config keeps the reference.

    ``threads`` bounds the CPU threads of the physics and of PyTorch (default: the cores this
    process may run on). Trainings that share a machine should split its cores: two trainings
    that each use every core are several times slower together than one alone (see the README).
    """
    if threads is not None and threads < 1:
        raise ConfigError(f"threads must be at least 1, got {threads}")
    if config.training.tensorboard and importlib.util.find_spec("tensorboard") is None:
        raise ConfigError("training.tensorboard = true needs the tensorboard package: pip install tensorboard")
    checkpoint = open_run(config, run_dir, resume)
    if config.training.init_from and checkpoint is None:
        init_folder = resolve_start_user(config.training.init_from, init_folder)
    record_run(config, run_dir)

    threads = threads or max(1, len(os.sched_getaffinity(0)))
    torch.set_num_threads(threads)
    vec = make_vec_env(config, threads=threads)
    if checkpoint is not None:
        step, path = checkpoint
        normalization_path = path.with_name(f"vecnormalize_{step}.pkl")
        env = (
            VecNormalize.load(str(normalization_path), VecMonitor(vec))
            if normalization_path.exists()
            else _wrap(vec, config)
        )
        model = model_class(config).load(path, env=env, device="cpu")
    else:
        env = _wrap(vec, config)
        model = make_model(config, env, run_dir)
        if config.training.init_from:
            initialise_from(
                model, env, config.training.init_from, config.training.init_partial, init_folder, task=config.task
            )
            if config.ppo.log_std_restart is not None:
                with torch.no_grad():
                    cast(torch.Tensor, model.policy.log_std).fill_(config.ppo.log_std_restart)
    curriculum = CurriculumCallback(Curriculum(config.curriculum))
    episodes = EpisodeStatsCallback(task_entry(config.task).trial_events)
    stopper = StopCallback(stop or threading.Event())
    exploration = ExplorationCallback(config.ppo.log_std_ceiling, config.training.total_steps)
    warmup = ValueWarmupCallback(config.ppo.value_warmup_steps)
    start_posture = StartPostureCallback(config.training.start_posture, config.training.total_steps)
    metrics = MetricsCallback(
        run_dir,
        config.training.total_steps,
        list(hooks or []),
        episodes,
        curriculum,
        exploration,
        warmup,
        start_posture,
    )
    checkpoints = CheckpointCallback(run_dir, config.training.checkpoint_every_steps)
    callbacks = CallbackList([curriculum, exploration, start_posture, warmup, episodes, metrics, checkpoints, stopper])
    start = time.perf_counter()
    remaining = config.training.total_steps - model.num_timesteps
    policy = None
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=callbacks, reset_num_timesteps=False)
        if not stopper.stopped:
            policy = run_dir / FINAL_POLICY
            write_atomic(policy, lambda tmp: model.save(tmp))
            write_atomic(run_dir / FINAL_NORMALIZATION, lambda tmp: env.save(str(tmp)))
    finally:
        save_checkpoint(model, run_dir)
        env.close()
    wall = time.perf_counter() - start
    return TrainResult(model.num_timesteps, stopper.stopped, wall, policy)
