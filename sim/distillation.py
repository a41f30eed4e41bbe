"""Distillation: a user that sees, taught by a user that reads the target (DAgger).

``distill(config, teacher, run_dir)`` trains the student that ``config`` describes (its perception, e.g. the eye
camera without ``target``; its network from ``ppo``) to act as the ``teacher`` acts. The environments observe what
both need; the student is shown its part, the teacher its own (:class:`PrivilegedView`). Every step, each
environment takes the teacher's action with the probability of the teacher mixing (falling over
``distillation.mixing_steps``) and else the student's; either way the teacher's action for that state is kept,
with the student's observation, in a buffer of the latest states. After each rollout the student's mean action
regresses onto the teacher's (mean squared error) on batches from that buffer. With ``distillation.learns =
"target"`` (the decoupled route, :class:`EstimatedTarget`) the labels are the target the teacher reads instead, and
the student is the teacher's policy acting on its estimate of them. A student under absolute control may also
relearn a teacher under relative control (eq. 2) with the teacher's observations: its labels are the excitations
the teacher commands (:func:`as_absolute`), so a PPO fine-tuning can start from the teacher's skill where a
posture's command is a level.

The run folder is an ordinary user's, so evaluation, reports and the platform load it as they load a trained
one: ``config.toml`` (the teacher pinned by its policy's checksum), ``checkpoints/`` (the student's policy and
observation statistics, and ``distill_<N>.pt`` with the optimiser and the step), ``metrics.jsonl`` (one line per
rollout: the loss, the teacher mixing, the success of the episodes the student ran alone) and, at the end,
``policy.zip`` and ``vecnormalize.pkl``. A resumed run continues from its last checkpoint with an empty buffer.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecNormalize
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn
from torch import nn

from sim.config import SHA256_PIN, CnnHead, ConfigError, DistillationSettings, RunConfig, parse_start
from sim.control import muscle_excitation
from sim.files import write_atomic
from sim.perception import IMAGE_KEYS, Proprioception, colour_planes
from sim.start_user import resolve_start_user, sha256_file
from sim.tasks import task_entry
from sim.tasks.base import EpisodeTrials, TrialEvents
from sim.teaching import check_student, relearns_control
from sim.training import (
    METRICS,
    Progress,
    ProgressHook,
    SimUserExtractor,
    linear_schedule,
    make_model,
    make_vec_env,
    open_run,
    record_run,
    save_checkpoint,
)
from sim.user import CHECKPOINTS, FINAL_NORMALIZATION, FINAL_POLICY, User, load_user


# -- the two views of one environment --------------------------------------------------------
class PrivilegedView(VecEnvWrapper):
    """Shows the student its observations; keeps the teacher's of the latest step in :attr:`teacher_obs`."""

    def __init__(self, venv: VecEnv, student_keys: list[str], teacher_keys: list[str]):
        space = cast(spaces.Dict, venv.observation_space)
        super().__init__(venv, observation_space=spaces.Dict({key: space[key] for key in student_keys}))
        self.student_keys, self.teacher_keys = student_keys, teacher_keys
        self.teacher_obs: dict[str, np.ndarray] = {}

    def _split(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        self.teacher_obs = {key: obs[key] for key in self.teacher_keys}
        return {key: obs[key] for key in self.student_keys}

    def reset(self) -> VecEnvObs:
        return self._split(cast(dict, self.venv.reset()))

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        for info in infos:
            if "terminal_observation" in info:
                info["terminal_observation"] = {key: info["terminal_observation"][key] for key in self.student_keys}
        return self._split(cast(dict, obs)), rewards, dones, infos


def environment_config(student: RunConfig, teacher: RunConfig) -> RunConfig:
    """The config of the environments a distillation runs: the student's, observing also what the teacher does
    (the pair checked first with `check_student`)."""
    theirs, ours = teacher.perception, student.perception
    perception = dataclasses.replace(
        ours,
        proprioception=ours.proprioception or theirs.proprioception,
        tactile=ours.tactile or theirs.tactile,
        stateful=ours.stateful or theirs.stateful,
        target=ours.target or theirs.target,
        target_relative_to=theirs.target_relative_to if theirs.target else ours.target_relative_to,
        target_fine_scale_m=theirs.target_fine_scale_m if theirs.target else ours.target_fine_scale_m,
    )
    return dataclasses.replace(student, perception=perception)


def as_absolute(actions: np.ndarray, proprioception: np.ndarray) -> np.ndarray:
    """Relative-control actions (eq. 2) as the absolute-control actions that command the same excitations, for a
    batch of raw proprioception (activations in [-1, 1])."""
    start, stop = Proprioception.ACTIVATIONS
    activation = (proprioception[:, start:stop].astype(np.float64) + 1.0) / 2.0
    return (2.0 * muscle_excitation(actions, activation, "relative") - 1.0).astype(np.float32)


def _keys(config: RunConfig, available: list[str]) -> list[str]:
    """Which of the environment's observations a user with ``config``'s perception has, in the env's order."""
    perception = config.perception
    wanted = {
        "proprioception": perception.proprioception,
        "vision": perception.vision is not None,
        "fovea": perception.fovea is not None,
        "tactile": perception.tactile,
        "target": perception.target,
        "stateful": perception.stateful,
    }
    return [key for key in available if wanted.get(key, False)]


# -- the decoupled route: an estimate of the target in front of the teacher's policy --------------
class EstimatedTarget(BaseFeaturesExtractor):
    """The features of the teacher's policy, computed from an estimate of the target it reads.

    A network of the student's size (the paper's CNN on ``vision`` and an MLP on the vector observations)
    estimates the teacher's ``target`` observation, normalised as the teacher normalises it; the teacher's
    own extractor then takes the estimate in the target's place and the student's other observations
    (normalised with the teacher's statistics) in theirs. Only the estimator learns."""

    def __init__(
        self,
        observation_space: spaces.Dict,
        teacher_space: spaces.Dict,
        teacher_kwargs: dict[str, Any],
        vector_features: int = 128,
        cnn_features: int = 128,
        cnn_head: CnnHead = "flatten",
    ):
        teacher = SimUserExtractor(teacher_space, **teacher_kwargs)
        super().__init__(observation_space, features_dim=teacher.features_dim)
        self.teacher_keys = list(teacher_space.spaces)
        seen = SimUserExtractor(observation_space, vector_features, cnn_features, cnn_head)
        target_size = int(np.prod(cast(spaces.Box, teacher_space["target"]).shape))
        width = seen.features_dim
        self.estimator = nn.Sequential(seen, nn.Linear(width, width), nn.LeakyReLU(), nn.Linear(width, target_size))
        self.teacher = teacher.requires_grad_(False)

    def estimate(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.estimator(observations)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        target = self.estimate(observations)
        return self.teacher({key: target if key == "target" else observations[key] for key in self.teacher_keys})


def _check_decoupled(student_keys: list[str], teacher: User) -> None:
    teacher_keys = list(cast(spaces.Dict, teacher.policy.observation_space).spaces)
    if teacher.policy.policy_kwargs.get("features_extractor_class") is not SimUserExtractor:
        raise ConfigError("learns = 'target' needs a teacher trained by simuser (its network reads the target)")
    wanted = {key for key in teacher_keys if key != "target"} | {"vision"} | (set(IMAGE_KEYS) & set(student_keys))
    if set(student_keys) != wanted:
        raise ConfigError(
            "with learns = 'target' the teacher's policy acts on the student's observations, so the student must "
            f"observe what the teacher does less the target, plus the eye: {sorted(wanted)}, not {sorted(student_keys)}"
        )


def decoupled_model(config: RunConfig, env: VecNormalize, run_dir: Path, teacher: User) -> PPO:
    """A policy that is the teacher's, weights and all, behind an estimator of the target (untrained) and with
    the teacher's statistics for the student's vector observations (the caller keeps them fixed: the teacher's
    policy expects them)."""
    theirs = teacher.policy.policy_kwargs
    kwargs: dict[str, Any] = {
        "features_extractor_class": EstimatedTarget,
        "features_extractor_kwargs": {
            "teacher_space": teacher.policy.observation_space,
            "teacher_kwargs": theirs.get("features_extractor_kwargs", {}),
            "vector_features": config.ppo.vector_features,
            "cnn_features": config.ppo.cnn_features,
            "cnn_head": config.ppo.cnn_head,
        },
        **{key: theirs[key] for key in ("net_arch", "activation_fn", "log_std_init") if key in theirs},
    }
    model = make_model(config, env, run_dir, policy_kwargs=kwargs)
    weights = model.policy.state_dict()
    for name, value in teacher.policy.policy.state_dict().items():
        for prefix in ("features_extractor.", "pi_features_extractor.", "vf_features_extractor."):
            if name.startswith(prefix):
                name = f"{prefix}teacher.{name.removeprefix(prefix)}"
                break
        weights[name] = value
    model.policy.load_state_dict(weights)
    if teacher.normalization is not None and env.norm_obs:
        for key in env.norm_obs_keys or []:
            env.obs_rms[key] = copy.deepcopy(teacher.normalization.obs_rms[key])
    return model


# -- the gathered states -----------------------------------------------------------------------
#: The most of the machine's memory a distillation's buffer may take; the rest is for the simulation, the
#: networks and a second run beside it.
BUFFER_MEMORY_SHARE = 0.5


class StateBuffer:
    """The latest ``capacity`` student observations (raw, before normalisation) with the teacher's actions.

    Images keep their depth planes as float16 and their colour planes (``colour_planes``: for an image key, the
    planes that are colour) as the eye's 256 levels, one byte each and exact: a state of both views in colour
    and depth then takes 68 kB where float16 throughout took 110 kB."""

    def __init__(
        self,
        space: spaces.Dict,
        action_size: int,
        capacity: int,
        memory_bytes: int | None = None,
        colour_planes: dict[str, list[int]] | None = None,
    ):
        """Refuses (:class:`ConfigError`) a capacity whose states would fill more than ``BUFFER_MEMORY_SHARE`` of
        ``memory_bytes`` (by default this machine's memory): such a run thrashes once its buffer fills."""
        shapes = {key: tuple(box.shape or ()) for key, box in space.spaces.items()}
        self._colour = {key: planes for key, planes in (colour_planes or {}).items() if planes and key in shapes}
        self._other = {
            key: [plane for plane in range(shapes[key][0]) if plane not in planes]
            for key, planes in self._colour.items()
        }
        # (shape of a state, dtype) of each array kept: every observation, and each image's colour levels.
        kept = {
            key: ((len(self._other[key]), *shape[1:]) if key in self._colour else shape,
                  np.float16 if key in IMAGE_KEYS else np.float32)
            for key, shape in shapes.items()
        }  # fmt: skip
        levels = {key: ((len(planes), *shapes[key][1:]), np.uint8) for key, planes in self._colour.items()}
        state_bytes = 4 * action_size + sum(
            np.dtype(dtype).itemsize * math.prod(shape) for shape, dtype in [*kept.values(), *levels.values()]
        )
        memory = memory_bytes or os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
        if capacity * state_bytes > BUFFER_MEMORY_SHARE * memory:
            raise ConfigError(
                f"distillation.buffer_size = {capacity} states of {state_bytes / 1e3:.0f} kB would take "
                f"{capacity * state_bytes / 1e9:.1f} GB, more than half of this machine's {memory / 1e9:.0f} GB; "
                f"set it to {int(BUFFER_MEMORY_SHARE * memory // state_bytes)} or fewer"
            )
        self.capacity, self.size, self._next = capacity, 0, 0
        self.state_bytes = state_bytes
        self._shapes = shapes
        self.obs = {key: np.zeros((capacity, *shape), dtype=dtype) for key, (shape, dtype) in kept.items()}
        self._levels = {key: np.zeros((capacity, *shape), dtype=dtype) for key, (shape, dtype) in levels.items()}
        self.actions = np.zeros((capacity, action_size), dtype=np.float32)

    def add(self, obs: dict[str, np.ndarray], actions: np.ndarray) -> None:
        rows = (self._next + np.arange(len(actions))) % self.capacity
        for key, values in obs.items():
            if key in self._colour:
                self._levels[key][rows] = np.rint((values[:, self._colour[key]] + 1.0) * 127.5)
                self.obs[key][rows] = values[:, self._other[key]]
            else:
                self.obs[key][rows] = values
        self.actions[rows] = actions
        self._next = int((rows[-1] + 1) % self.capacity)
        self.size = min(self.size + len(actions), self.capacity)

    def sample(self, count: int, rng: np.random.Generator) -> tuple[dict[str, np.ndarray], np.ndarray]:
        rows = rng.integers(0, self.size, size=count)
        out = {}
        for key, values in self.obs.items():
            if key in self._colour:
                image = np.empty((count, *self._shapes[key]), dtype=np.float32)
                # As the eye makes them (sim.perception.Vision): level / 127.5 - 1 in float32, so exactly the same.
                image[:, self._colour[key]] = self._levels[key][rows].astype(np.float32) / 127.5 - 1.0
                image[:, self._other[key]] = values[rows]
                out[key] = image
            else:
                out[key] = values[rows].astype(np.float32)
        return out, self.actions[rows]


# -- the policies' mean actions ------------------------------------------------------------------
def mean_action(model: PPO, obs: dict[str, np.ndarray], grad: bool = False) -> torch.Tensor:
    """The policy's mean action (before clipping to the action space) for a batch of normalised observations."""
    tensors = cast(dict[str, torch.Tensor], model.policy.obs_to_tensor(obs)[0])
    with torch.set_grad_enabled(grad):
        distribution = model.policy.get_distribution(tensors).distribution
        return cast(torch.distributions.Normal, distribution).mean


def teacher_labels(teacher: User, obs: dict[str, np.ndarray], learns: str) -> tuple[np.ndarray, np.ndarray]:
    """The teacher's actions for its raw observations ``obs``, and the labels the student learns: those actions,
    or (``learns = "target"``) the target observation normalised as the teacher's policy reads it."""
    normalized = cast(dict, obs if teacher.normalization is None else teacher.normalization.normalize_obs(obs))
    actions = np.clip(mean_action(teacher.policy, normalized).numpy(), -1.0, 1.0)
    return actions, np.asarray(normalized["target"], dtype=np.float32) if learns == "target" else actions


def teacher_action(teacher: User, obs: dict[str, np.ndarray]) -> np.ndarray:
    return teacher_labels(teacher, obs, "actions")[0]


def _mixing(settings: DistillationSettings, step: int) -> float:
    """The teacher mixing at ``step``: ``teacher_mixing`` falls linearly over ``mixing_steps``, then holds."""
    done = min(step / settings.mixing_steps, 1.0) if settings.mixing_steps else 1.0
    return linear_schedule(*settings.teacher_mixing)(1.0 - done)


# -- the run ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class DistillResult:
    steps_done: int
    stopped: bool
    wall_time_s: float
    policy: Path | None
    teacher: Path
    out_of_time: bool = False
    """Ended by ``distillation.wall_time_limit_s`` before its steps were done (the policy is written)."""


def pinned_teacher(reference: str, folder: Path) -> str:
    """``reference`` pinned to the checksum of the policy in ``folder`` (unchanged if it is pinned already)."""
    if parse_start(reference).pinned:
        return reference
    return f"{reference}{SHA256_PIN}{sha256_file(folder / FINAL_POLICY)}"


def _teacher_folder(reference: str) -> Path:
    folder = resolve_start_user(reference)
    if folder is None or not (folder / FINAL_POLICY).is_file():
        raise ConfigError(f"no run folder or shipped user {reference!r} with a {FINAL_POLICY} to learn from")
    return folder


def distill(
    config: RunConfig,
    run_dir: Path,
    *,
    teacher: str | None = None,
    resume: bool = False,
    hooks: list[ProgressHook] | None = None,
    stop: threading.Event | None = None,
    threads: int | None = None,
    teacher_folder: Path | None = None,
) -> DistillResult:
    """Distil ``config.distillation.teacher`` (or ``teacher``, a user reference) into the student ``config``
    describes, for ``config.training.total_steps`` environment steps. ``teacher_folder`` is where the teacher
    lies, for callers that name users by reference (the platform's ``shipped:<name>`` or a job id)."""
    settings = config.distillation or DistillationSettings()
    reference = teacher or settings.teacher
    if not reference:
        raise ConfigError("name the teacher: simuser distill TEACHER CONFIG, or distillation.teacher in the config")
    if threads is not None and threads < 1:
        raise ConfigError(f"threads must be at least 1, got {threads}")
    teacher_folder = teacher_folder or _teacher_folder(settings.teacher or reference)
    if teacher and settings.teacher:
        named = _teacher_folder(teacher)
        if sha256_file(named / FINAL_POLICY) != sha256_file(teacher_folder / FINAL_POLICY):
            raise ConfigError(
                f"the config's distillation.teacher is {settings.teacher!r}, a different user from {teacher!r}"
            )
    teacher_user = load_user(teacher_folder)
    settings = dataclasses.replace(settings, teacher=pinned_teacher(settings.teacher or reference, teacher_folder))
    config = dataclasses.replace(config, distillation=settings)
    check_student(config, teacher_user.config, reference)
    environment = environment_config(config, teacher_user.config)
    relearns = relearns_control(config, teacher_user.config)

    threads = threads or max(1, len(os.sched_getaffinity(0)))
    torch.set_num_threads(threads)
    vec = make_vec_env(environment, threads=threads)
    try:  # a refused run closes its environments (a worker process lives on)
        available = list(cast(spaces.Dict, vec.observation_space).spaces)
        student_keys, teacher_keys = _keys(config, available), _keys(teacher_user.config, available)
        view = PrivilegedView(vec, student_keys, teacher_keys)
        for key in teacher_keys:
            theirs = cast(spaces.Dict, teacher_user.policy.observation_space)[key].shape
            if cast(spaces.Dict, vec.observation_space)[key].shape != theirs:
                raise ConfigError(
                    f"the teacher's {key!r} observation has shape {theirs}, this task's "
                    f"{cast(spaces.Dict, vec.observation_space)[key].shape}: give the student the teacher's task_params"
                )
        learns_target = settings.learns == "target"
        if learns_target:
            _check_decoupled(student_keys, teacher_user)
        teacher_space = cast(spaces.Dict, teacher_user.policy.observation_space)
        labels_like = teacher_space["target"] if learns_target else view.action_space
        label_size = int(np.prod(cast(spaces.Box, labels_like).shape))
        # Before the run folder: a buffer that cannot fit is refused with nothing written.
        student_space = cast(spaces.Dict, view.observation_space)
        views = {"vision": config.perception.vision, "fovea": config.perception.fovea}
        colour = {
            key: colour_planes(eye, cast(spaces.Box, student_space[key]).shape[0])
            for key, eye in views.items()
            if eye is not None and key in student_space.spaces
        }
        buffer = StateBuffer(student_space, label_size, settings.buffer_size, colour_planes=colour)
        checkpoint = open_run(config, run_dir, resume)
        record_run(config, run_dir, teacher=settings.teacher)
    except BaseException:
        vec.close()
        raise
    vector_keys = [key for key in student_keys if key not in IMAGE_KEYS]
    if checkpoint is not None:
        step, path = checkpoint
        env = VecNormalize.load(str(path.with_name(f"vecnormalize_{step}.pkl")), view)
        student = PPO.load(path, env=env, device="cpu")
    else:
        env = VecNormalize(view, norm_obs=config.training.normalize_observations, norm_reward=False,
                           norm_obs_keys=vector_keys)  # fmt: skip
        if learns_target:
            student = decoupled_model(config, env, run_dir, teacher_user)
        else:
            student = make_model(config, env, run_dir)
            with torch.no_grad():
                # Under absolute control an action's unit is half an excitation's: the same noise in excitation.
                widened = math.log(2.0) if relearns else 0.0
                teacher_log_std = cast(torch.Tensor, teacher_user.policy.policy.log_std)
                cast(torch.Tensor, student.policy.log_std).copy_(teacher_log_std + widened)
    if learns_target:
        env.training = False  # the teacher's statistics, fixed
        parameters = list(cast(EstimatedTarget, student.policy.features_extractor).estimator.parameters())
    else:
        parameters = [p for name, p in student.policy.named_parameters() if name != "log_std"]
    optimiser = torch.optim.Adam(parameters, lr=settings.learning_rate)
    earlier_wall_s = 0.0  # a resumed run's parts before this one
    if checkpoint is not None:
        state = torch.load(path.with_name(f"distill_{step}.pt"), weights_only=True)
        optimiser.load_state_dict(state["optimiser"])
        student.num_timesteps = int(state["steps"])
        earlier_wall_s = float(state.get("wall_s", 0.0))

    rng = np.random.default_rng(config.training.seed + student.num_timesteps)
    events = task_entry(config.task).trial_events
    episodes = _StudentEpisodes(env.num_envs, events)
    stop = stop or threading.Event()
    last_checkpoint, total = student.num_timesteps, config.training.total_steps
    started = time.perf_counter()
    obs = cast(dict, env.reset())
    stopped = out_of_time = False

    def wall_s() -> float:
        return earlier_wall_s + time.perf_counter() - started

    try:
        while student.num_timesteps < total and not stopped and not out_of_time:
            rollout_start, rollout_step = time.perf_counter(), student.num_timesteps
            mixing = _mixing(settings, student.num_timesteps)
            for _ in range(settings.rollout_steps):
                taught, labels = teacher_labels(teacher_user, view.teacher_obs, settings.learns)
                if relearns:
                    taught = labels = as_absolute(taught, view.teacher_obs[Proprioception.key])
                own = np.clip(mean_action(student, obs).numpy(), -1.0, 1.0)
                by_teacher = rng.random(env.num_envs) < mixing
                buffer.add(cast(dict, env.get_original_obs()), labels)
                stepped, _, dones, infos = env.step(np.where(by_teacher[:, None], taught, own))
                obs = cast(dict, stepped)
                episodes.record(by_teacher, dones, infos)
                student.num_timesteps += env.num_envs
                if stop.is_set():
                    stopped = True
                    break
            loss = _update(student, optimiser, buffer, env, settings, rng)
            now = time.perf_counter()
            metrics: dict[str, Any] = {
                "step": student.num_timesteps,
                "time_s": round(time.time(), 3),
                "teacher_mixing": round(mixing, 4),
                "loss": round(loss, 6),
                **(_estimate_error(student, buffer, env, teacher_user, rng) if learns_target else {}),
                **episodes.recent(),
                "steps_per_s": round((student.num_timesteps - rollout_step) / max(now - rollout_start, 1e-9), 1),
            }
            with open(run_dir / METRICS, "a") as log:
                log.write(json.dumps(metrics) + "\n")
            rate = metrics["steps_per_s"]
            eta = max(0, total - student.num_timesteps) / rate if rate > 0 else float("inf")
            for hook in hooks or []:
                hook(Progress(student.num_timesteps, total, rate, eta, metrics))
            if student.num_timesteps - last_checkpoint >= config.training.checkpoint_every_steps:
                _checkpoint(student, optimiser, run_dir, wall_s())
                last_checkpoint = student.num_timesteps
            out_of_time = settings.wall_time_limit_s is not None and wall_s() >= settings.wall_time_limit_s
        policy = None
        if not stopped:
            policy = run_dir / FINAL_POLICY
            write_atomic(policy, lambda tmp: student.save(tmp))
            write_atomic(run_dir / FINAL_NORMALIZATION, lambda tmp: env.save(str(tmp)))
    finally:
        _checkpoint(student, optimiser, run_dir, wall_s())
        env.close()
    return DistillResult(student.num_timesteps, stopped, time.perf_counter() - started, policy, teacher_folder,
                         out_of_time=out_of_time and not stopped)  # fmt: skip


def _update(
    student: PPO,
    optimiser: torch.optim.Optimizer,
    buffer: StateBuffer,
    env: VecNormalize,
    settings: DistillationSettings,
    rng: np.random.Generator,
) -> float:
    """``updates_per_rollout`` gradient steps of the mean squared error to the teacher's labels (its actions, or
    the target it reads); the mean loss."""
    student.policy.set_training_mode(True)
    losses = []
    for _ in range(settings.updates_per_rollout):
        obs, labels = buffer.sample(min(settings.batch_size, buffer.size), rng)
        predicted = _prediction(student, cast(dict, env.normalize_obs(obs)), settings.learns, grad=True)
        loss = nn.functional.mse_loss(predicted, torch.as_tensor(labels))
        optimiser.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(student.policy.parameters(), student.max_grad_norm)
        optimiser.step()
        losses.append(loss.item())
    student.policy.set_training_mode(False)
    return float(np.mean(losses))


def _prediction(student: PPO, obs: dict[str, np.ndarray], learns: str, grad: bool = False) -> torch.Tensor:
    """What the student regresses onto the labels: its mean action, or its estimate of the target."""
    if learns == "actions":
        return mean_action(student, obs, grad)
    tensors = cast(dict[str, torch.Tensor], student.policy.obs_to_tensor(obs)[0])
    with torch.set_grad_enabled(grad):
        return cast(EstimatedTarget, student.policy.features_extractor).estimate(tensors)


def _estimate_error(
    student: PPO, buffer: StateBuffer, env: VecNormalize, teacher: User, rng: np.random.Generator, count: int = 256
) -> dict[str, float]:
    """How far the estimated target centre lies from the true one (cm) on gathered states: median and 90th
    percentile."""
    obs, labels = buffer.sample(min(count, buffer.size), rng)
    estimate = _prediction(student, cast(dict, env.normalize_obs(obs)), "target").numpy()
    scale = np.ones(3)
    if teacher.normalization is not None and teacher.normalization.norm_obs:
        stats = teacher.normalization.obs_rms["target"]
        scale = np.sqrt(stats.var[:3] + teacher.normalization.epsilon)
    error_cm = 100 * np.linalg.norm((estimate[:, :3] - labels[:, :3]) * scale, axis=1)
    return {
        "target_error_cm": round(float(np.median(error_cm)), 3),
        "target_error_p90_cm": round(float(np.quantile(error_cm, 0.9)), 3),
    }


def _checkpoint(student: PPO, optimiser: torch.optim.Optimizer, run_dir: Path, wall_s: float) -> None:
    save_checkpoint(student, run_dir)
    state = {"optimiser": optimiser.state_dict(), "steps": student.num_timesteps, "wall_s": wall_s}
    path = run_dir / CHECKPOINTS / f"distill_{student.num_timesteps}.pt"
    write_atomic(path, lambda tmp: torch.save(state, tmp))


class _StudentEpisodes:
    """Success of the finished episodes, of all and of those the student ran without a teacher's action."""

    def __init__(self, n_envs: int, events: TrialEvents):
        self._trials = EpisodeTrials(events, n_envs)
        self._helped = np.zeros(n_envs, dtype=bool)
        self.all: list[float] = []
        self.alone: list[float] = []

    def record(self, by_teacher: np.ndarray, dones: np.ndarray, infos: list[dict[str, Any]]) -> None:
        self._helped |= by_teacher
        for index, rate in self._trials.step(infos, dones):
            if rate is not None:
                self.all.append(rate)
                if not self._helped[index]:
                    self.alone.append(rate)
            self._helped[index] = False

    def recent(self, episodes: int = 100) -> dict[str, Any]:
        def mean(values: list[float]) -> float | None:
            return round(float(np.mean(values[-episodes:])), 4) if values else None

        # How many episodes the student's figure stands on: few while the teacher still acts now and then.
        return {
            "success_rate": mean(self.all),
            "student_success_rate": mean(self.alone),
            "student_episodes": min(episodes, len(self.alone)),
            "episodes": len(self.all),
        }
