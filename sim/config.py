"""Typed run configuration, read from and written to TOML.

A run config names the task and its parameters, the perception set, control and effort, the
PPO hyperparameters, the training budget and an optional curriculum. Unknown keys, values of the
wrong type and numbers that are not finite are rejected with the key's full name and the valid choices;
every number has a range, declared with ``bounded`` (:mod:`sim.bounds`) beside its default.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from sim.body import INDEPENDENT_JOINTS
from sim.bounds import bounded, check_bounds
from sim.control import ControlConfig
from sim.perception import FoveaConfig, VisionConfig
from sim.tasks import task_entry


class ConfigError(ValueError):
    """A config file or value that cannot be used; the message says which key and why."""


# -- the user a training starts from ---------------------------------------------------------
SHA256_PIN = "@sha256:"
GIT_PREFIX = "git:"
RUN_PREFIX = "run:"


@dataclass(frozen=True)
class StartReference:
    """``training.init_from`` taken apart; :mod:`sim.start_user` finds and checks the user it names."""

    source: str
    """A shipped user's name or a run folder; with ``commit``, the user's folder in the repository; with
    ``of_run``, the config file (from the repository's root) whose run it is."""
    sha256: str = ""
    """The checksum the user's ``policy.zip`` must have; empty: any."""
    commit: str = ""
    """The commit whose tree holds the user (``git:<commit>:<folder>``)."""
    of_run: bool = False
    """``run:<config file>``: the run that config trains, for a stage that no commit holds."""

    @property
    def pinned(self) -> bool:
        """Whether this names one user for good, whatever is shipped or retrained later."""
        return bool(self.sha256 or self.commit or self.of_run)


def parse_start(init_from: str) -> StartReference:
    """``training.init_from`` as a :class:`StartReference`; a malformed pin is a :class:`ConfigError`."""
    where = f"training.init_from = {init_from!r}"
    source, pin, sha256 = init_from.partition(SHA256_PIN)
    if pin and not re.fullmatch(r"[0-9a-f]{64}", sha256):
        raise ConfigError(f"{where}: {SHA256_PIN} must be followed by the 64 hex digits of the user's policy.zip")
    if source.startswith(GIT_PREFIX):
        commit, _, folder = source.removeprefix(GIT_PREFIX).partition(":")
        if not re.fullmatch(r"[0-9a-f]{40}", commit) or not folder:
            raise ConfigError(f"{where}: write git:<the commit's 40 hex digits>:<the user's folder in the repository>")
        return StartReference(folder, sha256, commit=commit)
    if source.startswith(RUN_PREFIX):
        config_file = source.removeprefix(RUN_PREFIX)
        if not config_file.endswith(".toml"):
            raise ConfigError(f"{where}: write run:<the config file, from the repository's root>")
        return StartReference(config_file, sha256, of_run=True)
    return StartReference(source, sha256)


CnnHead = Literal["flatten", "keypoints"]


@dataclass(frozen=True)
class PerceptionSettings:
    """Which perception modules the user has."""

    proprioception: bool = True
    vision: VisionConfig | None = None
    """A ``[perception.vision]`` table enables the eye camera."""
    fovea: FoveaConfig | None = None
    """A ``[perception.fovea]`` table adds the foveal view: a narrow second eye whose gaze follows the
    fingertip (:class:`sim.perception.FoveaConfig`)."""
    tactile: bool = False
    target: bool = True
    """Observe the target's position directly instead of seeing it."""
    target_relative_to: Literal["eye", "fingertip", "eye_and_fingertip"] = "eye"
    """The target's position relative to the eye, or to the fingertip (hand and target seen together), or
    both: the eye's first, the fingertip's appended (so that a user trained on the eye's starts from its own
    weights with ``training.init_partial``)."""
    target_fine_scale_m: float = bounded(0.0, at_least=0, at_most=1)
    """With ``target``: also observe ``tanh((target - fingertip) / scale)`` on each axis (0: not), the
    misalignment of fingertip and target judged finely when the two are close, as the eye judges a
    fingertip over a key; the target's position alone is normalised over the whole reach, so that a
    centimetre is a twentieth of its spread. Appended last, after what ``target_relative_to`` gives."""
    stateful: bool = True


@dataclass(frozen=True)
class PPOSettings:
    """stable-baselines3 PPO hyperparameters and the policy network."""

    n_envs: int = bounded(16, at_least=1, at_most=256)
    """Environments stepped in parallel."""
    n_steps: int = bounded(128, at_least=2, at_most=100_000)
    """Steps per environment per rollout."""
    batch_size: int = bounded(512, at_least=2, at_most=1_000_000)
    """Minibatch size; at most ``n_envs * n_steps``."""
    n_epochs: int = bounded(5, at_least=1, at_most=100)
    learning_rate: float = bounded(3e-4, above=0, at_most=1)
    learning_rate_final: float = bounded(3e-5, at_least=0, at_most=1)
    """The learning rate decays linearly from ``learning_rate`` to this over the training (0: to zero)."""
    gamma: float = bounded(0.99, above=0, at_most=1)
    gae_lambda: float = bounded(0.95, above=0, at_most=1)
    clip_range: float = bounded(0.2, above=0, at_most=1)
    ent_coef: float = bounded(0.0, at_least=0, at_most=1)
    vf_coef: float = bounded(0.5, at_least=0, at_most=10)
    max_grad_norm: float = bounded(0.5, above=0, at_most=100)
    target_kl: float | None = bounded(None, above=0, at_most=10)
    """Stop a rollout's epochs early beyond this KL divergence; unset: never."""
    log_std_init: float = bounded(-1.0, at_least=-10, at_most=2)
    """Initial log standard deviation of the Gaussian actions (SB3's default is 0)."""
    log_std_ceiling: tuple[float, ...] = bounded((), at_least=-10, at_most=2)
    """Decaying exploration noise: empty for none, or ``[start, final]``, a ceiling on every action's log
    standard deviation that falls linearly from ``start`` at step 0 to ``final`` at ``training.total_steps``
    (by the training's step count, so a resumed run continues the same schedule). PPO leaves the noise where
    the gradient puts it, and a noise too large to stay inside a 1 cm target teaches the mean nothing about
    staying there."""
    log_std_restart: float | None = bounded(None, at_least=-10, at_most=2)
    """With ``training.init_from``: every action's log standard deviation starts at this instead of where the
    start user's training left it (empty: where it was), so that a user whose noise has fallen to a few percent
    of the action range explores again; ``log_std_ceiling`` brings it back down over the run."""
    value_warmup_steps: int = bounded(0, at_least=0, at_most=1_000_000_000)
    """For this many steps from the start of a training, PPO's updates move only the value function (its own
    layers; the encoder it shares with the policy stays as it is), so that a policy taken from elsewhere (a
    distilled student, whose value head never learnt) acts unchanged while its critic learns what its states
    are worth. 0: none."""
    bound_mean_actions: bool = False
    """Keep every mean action where the env does not clip it (false: SB3's PPO). A mean beyond the clip
    samples the same action whatever the noise, so PPO's gradient for it vanishes and the muscle stays fully
    on or off for good: precise3 had a quarter of its mean actions more than three noise deviations beyond
    [-1, 1], and half its muscles at full activation. After each PPO update, a pass of gradient steps over
    the rollout on the squared excess beyond the clip brings them back, where the noise and the reward
    (its effort cost too) reach them again. Under relative control the clip begins at 1 - activation above
    and -activation below, read from the proprioception. Measured on precise3 only, where it failed (training
    success 65 % to 0 within 110 k steps: pulling a quarter of the outputs drags the others along)."""
    net_arch: tuple[int, ...] = bounded((256, 256), at_least=1, at_most=4096)
    """Hidden layers (LeakyReLU) after the encoders, for policy and value alike; each 1 to 4096 wide."""
    vector_features: int = bounded(128, at_least=1, at_most=4096)
    """Width of the MLP encoder of the vector observations."""
    cnn_features: int = bounded(128, at_least=1, at_most=4096)
    """Width of the CNN encoder's output for vision."""
    cnn_head: CnnHead = "flatten"
    """How the CNN's last feature maps become its features: ``flatten`` (the paper's: a linear layer on the
    flattened maps, one weight per place in the image) or ``keypoints`` (each map's expected position under a
    spatial softmax and its value there, then the linear layer: the same weights wherever a target is)."""

    def __post_init__(self) -> None:
        # TOML gives lists; the settings stay hashable.
        object.__setattr__(self, "log_std_ceiling", tuple(self.log_std_ceiling))
        check_bounds(self)
        if len(self.log_std_ceiling) not in (0, 2):
            raise ConfigError(
                f"ppo.log_std_ceiling takes [start, final] (two log standard deviations) or nothing, "
                f"got {list(self.log_std_ceiling)}"
            )


MAX_CHECKPOINTS = 1000
"""Checkpoints one run may write (``total_steps / checkpoint_every_steps``): each holds the policy and the
optimiser's state, megabytes apiece."""


@dataclass(frozen=True)
class StartPostureSettings:
    """Training episodes that start with the arm away from rest (hanging, the elbow straight), each joint's
    angle drawn uniformly between two bounds. Every episode starts at rest otherwise, and so does every
    evaluation: a policy sees only the postures its own movements lead to, and one that never goes into a
    posture (the upper arm behind the body, which targets near and below the shoulder need) cannot learn
    what that posture is good for. A joint whose bounds are equal keeps its rest angle."""

    share: float = bounded(0.0, at_least=0, at_most=1)
    """Share of the training episodes that start so (0: none, the paper's)."""
    elv_angle_deg: tuple[float, ...] = bounded((0.0, 0.0), at_least=-180, at_most=180)
    """The plane of elevation: 0 the arm raised sideways, 90 forwards, negative behind the body."""
    shoulder_elv_deg: tuple[float, ...] = bounded((0.0, 0.0), at_least=-180, at_most=180)
    shoulder_rot_deg: tuple[float, ...] = bounded((0.0, 0.0), at_least=-180, at_most=180)
    elbow_flexion_deg: tuple[float, ...] = bounded((0.0, 0.0), at_least=-180, at_most=180)
    pro_sup_deg: tuple[float, ...] = bounded((0.0, 0.0), at_least=-180, at_most=180)
    toward_rest: tuple[float, ...] = bounded((0.0, 0.0), at_least=0, at_most=1)
    """How far each drawn posture is brought back towards rest, as a share of the way: the first value at the
    run's start, the second at its end, linear in the steps between. ``[0, 1]`` is a reverse curriculum: the
    episodes away from rest start where drawn at first (where the hand reaches what it misses) and ever nearer
    rest as the run goes on, so that the policy learns the way there from rest a step at a time. ``[0, 0]``:
    where drawn for the whole run."""

    def __post_init__(self) -> None:
        check_bounds(self)
        for joint in INDEPENDENT_JOINTS:
            bounds = getattr(self, f"{joint}_deg")
            if len(bounds) != 2 or bounds[0] > bounds[1]:
                raise ValueError(f"start_posture.{joint}_deg takes two angles, the lower first, not {list(bounds)}")
        if len(self.toward_rest) != 2:
            raise ValueError(
                "start_posture.toward_rest takes [start, end] (two shares of the way to rest), "
                f"not {list(self.toward_rest)}"
            )

    def toward_rest_at(self, step: int, total_steps: int) -> float:
        """The share of the way to rest at ``step`` of a run of ``total_steps``."""
        start, end = self.toward_rest
        progress = min(step / total_steps, 1.0) if total_steps else 1.0
        return start + (end - start) * progress

    def ranges_rad(self) -> dict[str, tuple[float, float]]:
        """Each joint whose bounds differ, with its bounds in radians."""
        ranges = {}
        for joint in INDEPENDENT_JOINTS:
            low, high = getattr(self, f"{joint}_deg")
            if low != high:
                ranges[joint] = (math.radians(low), math.radians(high))
        return ranges


@dataclass(frozen=True)
class TrainingSettings:
    total_steps: int = bounded(3_000_000, at_least=0, at_most=1_000_000_000)
    """Environment steps to train for; 0 with ``init_from`` writes the source user as this run's policy."""
    seed: int = bounded(0, at_least=0, at_most=2**32 - 1)
    checkpoint_every_steps: int = bounded(200_000, at_least=1, at_most=1_000_000_000)
    """At least ``total_steps / MAX_CHECKPOINTS``; a checkpoint is also written when the training ends."""
    normalize_observations: bool = True
    normalize_rewards: bool = True
    tensorboard: bool = False
    init_from: str = ""
    """A run folder or shipped user (e.g. ``"pointing"``) whose policy weights and observation
    normalisation start this run instead of random ones: fine-tuning with new hyperparameters or
    task parameters, or reusing a trained controller for a related task (paper §5.2). Its
    observation and action spaces must match this run's, unless ``init_partial``.
    A shipped user changes when it is retrained; a config that is a record names its start for good
    (:func:`parse_start`): ``"tracking@sha256:<hex>"`` (the user's ``policy.zip`` must have that checksum),
    ``"git:<commit>:sim/users/pointing"`` (the user as that commit holds it) or
    ``"run:configs/<file>.toml"`` (the run that config trains, for a stage no commit holds)."""
    init_partial: bool = False
    """With ``init_from``: reuse a user trained on another task, which may observe less or other
    things than this run (e.g. the tracking user's reaching as the start of choice reaction).
    Its policy weights and observation statistics carry over for what both observe (an
    observation of the same name and size; of the target observation, whose details differ
    between tasks, its position and radius); everything else this run observes starts with zero weight,
    so the run starts out acting as the source user does. The value function and the return
    statistics start fresh: the rewards differ."""
    start_posture: StartPostureSettings = StartPostureSettings()
    """Training episodes that start away from the arm at rest (``[training.start_posture]``)."""

    def __post_init__(self) -> None:
        check_bounds(self)
        parse_start(self.init_from)
        if self.total_steps > MAX_CHECKPOINTS * self.checkpoint_every_steps:
            raise ValueError(
                f"checkpoint_every_steps = {self.checkpoint_every_steps} would write more than {MAX_CHECKPOINTS} "
                f"checkpoints in {self.total_steps} steps; set it to at least "
                f"{math.ceil(self.total_steps / MAX_CHECKPOINTS)}"
            )


@dataclass(frozen=True)
class CurriculumPoint:
    """Task parameters at a training step; numeric values are interpolated between points."""

    step: int = bounded(at_least=0, at_most=1_000_000_000)
    task_params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_bounds(self)


@dataclass(frozen=True)
class DistillationSettings:
    """Training a user that sees from one that reads the target (``simuser distill``, :mod:`sim.distillation`).

    DAgger: the student acts, the teacher labels every state the student visits with its own action (or, with
    ``learns = "target"``, the target it reads), and the student regresses onto the labels over the states
    gathered so far. While the teacher mixing is above zero, each action is the teacher's with that
    probability, so the first states look like the teacher's own. The student's observation is this config's
    perception (e.g. the eye camera, no ``target``); ``ppo`` gives its network, ``training`` its steps, seed
    and checkpoints."""

    teacher: str = ""
    """The user whose actions label the states, named as ``training.init_from`` names a user; the run's
    config records it pinned (``<name>@sha256:<hex>``)."""
    learns: Literal["actions", "target"] = "actions"
    """What the student learns from the teacher. ``actions``: a network of its own (``ppo``'s) regresses onto
    the teacher's actions. ``target`` (the decoupled route): a network estimates, from what the student
    observes, the target observation the teacher reads, and the teacher's own policy, unchanged, acts on the
    estimate; the student must observe what the teacher does, less the target."""
    teacher_mixing: tuple[float, ...] = bounded((1.0, 0.0), at_least=0, at_most=1)
    """``[start, final]``: probability that an action is the teacher's, falling linearly over ``mixing_steps``."""
    mixing_steps: int = bounded(200_000, at_least=0, at_most=1_000_000_000)
    rollout_steps: int = bounded(64, at_least=1, at_most=100_000)
    """Steps per environment gathered between two rounds of updates."""
    updates_per_rollout: int = bounded(16, at_least=1, at_most=100_000)
    """Gradient steps after each rollout, each on a batch drawn from the gathered states."""
    batch_size: int = bounded(64, at_least=1, at_most=100_000)
    """On one core the eye's CNN learns from 64 states at a time at 0.84 ms a state, from 256 at 1.5 ms (cache)."""
    buffer_size: int = bounded(100_000, at_least=1, at_most=10_000_000)
    """States kept (the oldest are dropped); an image state of the paper's eye takes about 20 kB, of both eyes
    in colour and depth about 69 kB."""
    learning_rate: float = bounded(3e-4, above=0, at_most=1)
    wall_time_limit_s: float | None = bounded(None, above=0, at_most=30 * 24 * 3600)
    """End the distillation once it has run this long from its first step (a resumed run's parts added up),
    as if its steps were done: the policy is written and the run is a user. Where a run must fit a budget of
    time (issue 17's hour: 3600); the steps it reached are in its metrics and provenance."""

    def __post_init__(self) -> None:
        check_bounds(self)
        object.__setattr__(self, "teacher_mixing", tuple(self.teacher_mixing))
        if len(self.teacher_mixing) != 2:
            raise ValueError(
                f"distillation.teacher_mixing takes [start, final] (probabilities), got {list(self.teacher_mixing)}"
            )
        parse_start(self.teacher)


@dataclass(frozen=True)
class RunConfig:
    task: str = "pointing"
    task_params: dict[str, Any] = field(default_factory=dict)
    """Fields of the task's config class (e.g. ``PointingConfig``); unset ones keep their defaults."""
    action_rate_hz: float = bounded(20.0, above=0, at_most=500)
    """Policy (control) rate; the physics runs at 500 Hz."""
    perception: PerceptionSettings = PerceptionSettings()
    control: ControlConfig = ControlConfig()
    ppo: PPOSettings = PPOSettings()
    training: TrainingSettings = TrainingSettings()
    curriculum: tuple[CurriculumPoint, ...] = ()
    distillation: DistillationSettings | None = None
    """A ``[distillation]`` table: this user learns from a teacher's actions (``simuser distill``), not PPO."""

    def __post_init__(self) -> None:
        check_bounds(self)
        config_class = task_entry(self.task).config_class
        self.task_config(self.task_params)
        steps = [point.step for point in self.curriculum]
        if steps != sorted(steps):
            raise ConfigError("curriculum points must have increasing steps")
        names = {f.name for f in dataclasses.fields(config_class)}
        for point in self.curriculum:
            unknown = set(point.task_params) - names
            if unknown:
                raise ConfigError(
                    f"unknown task parameter(s) {sorted(unknown)} in [[curriculum]]; valid: {sorted(names)}"
                )
            self.task_config({**self.task_params, **point.task_params})
        if self.ppo.batch_size > self.ppo.n_envs * self.ppo.n_steps:
            raise ConfigError("ppo.batch_size must not exceed ppo.n_envs * ppo.n_steps")
        if self.ppo.log_std_restart is not None and not self.training.init_from:
            raise ConfigError(
                "ppo.log_std_restart restarts the noise of a trained start (training.init_from); "
                "a run from scratch sets its noise with ppo.log_std_init"
            )
        if self.distillation is not None and self.training.init_from:
            raise ConfigError(
                "a [distillation] student starts fresh and learns from its teacher: drop training.init_from"
            )
        if self.training.init_partial and not self.training.init_from:
            raise ConfigError("training.init_partial needs training.init_from (the user to start from)")

    def task_config(self, params: dict[str, Any] | None = None) -> Any:
        """The task's config dataclass with ``params`` (default: ``task_params``) applied."""
        config_class = task_entry(self.task).config_class
        params = self.task_params if params is None else params
        names = {f.name for f in dataclasses.fields(config_class)}
        unknown = set(params) - names
        if unknown:
            raise ConfigError(f"unknown key(s) {sorted(unknown)} in [task_params]; valid: {sorted(names)}")
        try:
            return config_class(**params)
        except (TypeError, ValueError) as error:
            raise ConfigError(f"[task_params]: {error}") from None


def _convert(value: Any, annotation: Any, where: str) -> Any:
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(annotation)
        if value is None or (value is False and type(None) in options):
            return None
        errors = []
        for option in options:
            if option is type(None):
                continue
            try:
                return _convert(value, option, where)
            except ConfigError as error:
                errors.append(str(error))
        raise ConfigError(errors[0])
    if dataclasses.is_dataclass(annotation) and isinstance(annotation, type):
        if not isinstance(value, dict):
            raise ConfigError(f"{where} must be a table")
        return from_mapping(annotation, value, where)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{where} must be an array")
        item_type = typing.get_args(annotation)[0]
        return tuple(_convert(item, item_type, f"{where}[{i}]") for i, item in enumerate(value))
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where} must be a table")
        return dict(value)
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where} must be a number, not {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{where} must be a finite number, not {value!r}")
        return float(value)
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} must be an integer, not {value!r}")
        return value
    if annotation is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} must be true or false, not {value!r}")
        return value
    if annotation is str or typing.get_origin(annotation) is typing.Literal:
        allowed = typing.get_args(annotation)
        if not isinstance(value, str) or (allowed and value not in allowed):
            choices = f" (one of {', '.join(map(repr, allowed))})" if allowed else ""
            raise ConfigError(f"{where} must be a string{choices}, not {value!r}")
        return value
    return value


def from_mapping(cls: type, mapping: dict[str, Any], where: str = "") -> Any:
    """Build the dataclass ``cls`` from a parsed TOML table, strictly."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(mapping) - set(fields)
    if unknown:
        table = f"[{where}]" if where else "the top level"
        raise ConfigError(f"unknown key(s) {sorted(unknown)} in {table}; valid keys: {', '.join(fields)}")
    values = {}
    for name, value in mapping.items():
        key = f"{where}.{name}" if where else name
        values[name] = _convert(value, hints[name], key)
    try:
        return cls(**values)
    except ConfigError:
        raise
    except (TypeError, ValueError) as error:
        raise ConfigError(f"[{where or 'top level'}]: {error}") from None


EXTEND = "extend"
"""The top-level key naming the config file a config extends (relative to its own folder)."""


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as file:
            return tomllib.load(file)
    except FileNotFoundError:
        raise ConfigError(f"config file {path} does not exist") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path} is not valid TOML: {error}") from None


def config_chain(path: Path) -> list[tuple[Path, dict[str, Any]]]:
    """The config file and the files it extends, root first, each with its own keys (``extend`` removed)."""
    chain: list[tuple[Path, dict[str, Any]]] = []
    path = Path(os.path.normpath(path))
    while True:
        if any(path.resolve() == seen.resolve() for seen, _ in chain):
            names = " -> ".join(str(seen) for seen in [*(seen for seen, _ in reversed(chain)), path])
            raise ConfigError(f"config files extend each other in a cycle: {names}")
        data = _read_toml(path)
        parent = data.pop(EXTEND, None)
        chain.insert(0, (path, data))
        if parent is None:
            return chain
        if not isinstance(parent, str):
            raise ConfigError(f"{path}: extend must be a config file's name relative to this one, not {parent!r}")
        parent_path = Path(os.path.normpath(path.parent / parent))
        if not parent_path.is_file():
            raise ConfigError(f"{path}: extend = {parent!r}, but there is no config file {parent_path}")
        path = parent_path


def merge_configs(parent: dict[str, Any], child: dict[str, Any]) -> dict[str, Any]:
    """``child``'s keys over ``parent``'s: tables merge key by key, anything else (arrays such as
    ``[[curriculum]]`` too) is replaced whole."""
    merged = dict(parent)
    for key, value in child.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = merge_configs(merged[key], value)
        else:
            merged[key] = value
    return merged


def load_mapping(path: Path) -> dict[str, Any]:
    """The keys of a config file merged over those of the files it extends."""
    merged: dict[str, Any] = {}
    for _, data in config_chain(path):
        merged = merge_configs(merged, data)
    return merged


def load_config(path: Path) -> RunConfig:
    """A run config from a TOML file and the files it extends (``extend = "<file>"``, recursively)."""
    return from_mapping(RunConfig, load_mapping(path))


def _to_plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _to_plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple | list):
        return [_to_plain(item) for item in value]
    if isinstance(value, dict):
        return {key: _to_plain(item) for key, item in value.items()}
    return value


def to_mapping(config: RunConfig) -> dict[str, Any]:
    """The config as plain dicts and lists, every default filled in (the resolved config)."""
    return _to_plain(config)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(item) for item in value) + "]"
    raise TypeError(f"cannot write {value!r} to TOML")


def _toml_table(mapping: dict[str, Any], name: str, lines: list[str]) -> None:
    scalars = {k: v for k, v in mapping.items() if v is not None and not isinstance(v, dict) and not _is_tables(v)}
    if name and (scalars or not mapping):
        lines.append(f"\n[{name}]")
    lines.extend(f"{key} = {_toml_value(value)}" for key, value in scalars.items())
    for key, value in mapping.items():
        child = f"{name}.{key}" if name else key
        if isinstance(value, dict):
            _toml_table(value, child, lines)
        elif _is_tables(value):
            for item in value:
                lines.append(f"\n[[{child}]]")
                _toml_table_body(item, child, lines)


def _toml_table_body(mapping: dict[str, Any], name: str, lines: list[str]) -> None:
    lines.extend(f"{k} = {_toml_value(v)}" for k, v in mapping.items() if v is not None and not isinstance(v, dict))
    for key, value in mapping.items():
        if isinstance(value, dict):
            lines.append(f"[{name}.{key}]")
            lines.extend(f"{k} = {_toml_value(v)}" for k, v in value.items())


def _is_tables(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(item, dict) for item in value)


def dump_config(config: RunConfig) -> str:
    """TOML text that ``load_config`` reads back into an equal config (``None`` values omitted)."""
    lines: list[str] = []
    _toml_table(to_mapping(config), "", lines)
    return "\n".join(lines).lstrip("\n") + "\n"


# -- comparing configs -----------------------------------------------------------------------
def effective_mapping(config: RunConfig) -> dict[str, Any]:
    """:func:`to_mapping` with ``task_params`` as the task's whole config (its defaults filled in), so that
    two configs that train alike compare equal."""
    mapping = to_mapping(config)
    mapping["task_params"] = _to_plain(config.task_config())
    return mapping


def flatten_mapping(mapping: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested mapping as one level of dotted keys (an empty table is a value)."""
    flat: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            flat |= flatten_mapping(value, f"{name}.")
        else:
            flat[name] = value
    return flat


def mapping_differences(ours: dict[str, Any], theirs: dict[str, Any]) -> list[str]:
    """The keys in which two (nested) mappings differ, as ``key: ours -> theirs`` lines."""
    a, b = flatten_mapping(ours), flatten_mapping(theirs)
    keys = sorted(a.keys() | b.keys())
    return [f"{key}: {a.get(key)!r} -> {b.get(key)!r}" for key in keys if a.get(key) != b.get(key)]


def config_differences(ours: RunConfig, theirs: RunConfig) -> list[str]:
    """The keys in which two configs train differently, as ``key: ours -> theirs`` lines."""
    return mapping_differences(effective_mapping(ours), effective_mapping(theirs))


def _without(mapping: dict[str, Any], key_path: tuple[str, ...]) -> dict[str, Any]:
    head, *rest = key_path
    trimmed = dict(mapping)
    if rest:
        trimmed[head] = _without(mapping[head], tuple(rest))
    else:
        del trimmed[head]
    return trimmed


def _leaves(mapping: dict[str, Any], prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """Key paths of a parsed TOML table: values that are not tables, arrays (replaced whole) and empty tables."""
    leaves = []
    for key, value in mapping.items():
        if isinstance(value, dict) and value:
            leaves += _leaves(value, (*prefix, key))
        else:
            leaves.append((*prefix, key))
    return leaves


def restated_keys(path: Path) -> list[str]:
    """The keys that a config file sets to what they are without it: what the file it extends resolves
    to, or for a file that extends none the defaults (``task`` excepted: it says what the file is about)."""
    chain = config_chain(path)
    parent: dict[str, Any] = {}
    for _, data in chain[:-1]:
        parent = merge_configs(parent, data)
    own = chain[-1][1]
    resolved = effective_mapping(from_mapping(RunConfig, merge_configs(parent, own)))
    restated = []
    for key_path in _leaves(own):
        if key_path == ("task",):
            continue
        try:
            without = effective_mapping(from_mapping(RunConfig, merge_configs(parent, _without(own, key_path))))
        except ConfigError:
            continue  # the key is needed, whatever its value
        if without == resolved:
            restated.append(".".join(key_path))
    return restated


def perception_record(config: RunConfig) -> dict[str, Any]:
    """What a user perceives, for its summaries and reports: ``kind`` is ``vision`` for a user that finds its
    target through the eye alone, ``privileged`` for one that reads the target's coordinates."""
    perception, vision, fovea = config.perception, config.perception.vision, config.perception.fovea
    sees = vision is not None or fovea is not None
    return {
        "kind": "vision" if sees and not perception.target else "privileged",
        "eye_channels": list(vision.ordered_channels) if vision is not None else [],
        "eye_px": [vision.width_px, vision.height_px] if vision is not None else None,
        "fovea": None if fovea is None else {"px": [fovea.width_px, fovea.height_px], "fovy_deg": fovea.fovy_deg},
        "target_coordinates": perception.target,
        "teacher": config.distillation.teacher if config.distillation is not None else None,
    }
