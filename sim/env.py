"""The simulated user as a Gymnasium environment: body + perception + task + control."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from sim.body import FINGERTIP_SITE, INDEPENDENT_JOINTS, MUSCLES, BodyConfig, joint_name, landmarks
from sim.control import ControlConfig, add_motor_noise, excitation_change, muscle_excitation, neural_effort
from sim.perception import (
    Fovea,
    FoveaConfig,
    Perception,
    Proprioception,
    ProprioceptionConfig,
    Tactile,
    TargetFrame,
    TargetPerception,
    Vision,
    VisionConfig,
)
from sim.physics import DataPhysics, Physics
from sim.scene import BODY_PREFIX, EyeConfig, compile_cached, scene_spec
from sim.tasks import task_entry


def _scene(task_name: str, task_config: Any, body: BodyConfig, eye: EyeConfig) -> mujoco.MjSpec:
    entry = task_entry(task_name)
    task = entry.task_class(task_config, landmarks(body))
    return scene_spec(task.build(), task.prefix, task.focus_point, body, eye)


class StatefulInformation:
    """The task's own observation (targets left, dwell time, ...)."""

    key = "stateful"

    def __init__(self, task):
        self._task = task

    def space(self) -> spaces.Box:
        return self._task.stateful_space()

    def reset(self, model: mujoco.MjModel, physics: Physics) -> None:
        pass

    def observe(self, model: mujoco.MjModel, physics: Physics) -> np.ndarray:
        return self._task.stateful_observation()

    def close(self) -> None:
        pass


class SimUserEnv(gym.Env):
    """A muscle-driven arm doing an interactive task.

    Observation: a dict with one entry per perception module — ``proprioception`` (see
    :class:`sim.perception.Proprioception`), ``vision`` (``(C, 80, 120)`` in [-1, 1]),
    ``tactile`` (fingertip force, N) and ``stateful`` (the task's information).

    Action: 26 values in [-1, 1], one per muscle in :data:`sim.body.MUSCLES` order, turned into
    excitations by relative control (eq. 2) unless ``control.mode == "absolute"``.

    Reward: the task's reward terms minus ``control.effort_weight`` times the neural effort
    (eq. 3). ``info`` carries every term (``reward_<term>``, ``effort``, ``effort_cost``) and
    the task's events.

    Args:
        task: registered task name (see :data:`sim.tasks.TASKS`).
        task_config: the task's config dataclass; defaults to the paper's parameters.
        vision: ``True`` for the task's default vision, ``False`` for none, or a VisionConfig.
        fovea: the foveal view whose gaze follows the fingertip (``fovea`` entry), or ``None``.
        proprioception: include proprioception (``True``), or a ProprioceptionConfig.
        tactile: ``None`` for the task's default, or ``True``/``False``.
        target: observe the target's position relative to the eye and its radius directly
            (``target`` entry) — the fast-learning stand-in for seeing it; ``target_relative_to``
            is ``"eye"`` or ``"fingertip"``.
        stateful: include the task's stateful information (if it has any).
        control: control mode, effort weight and motor noise.
        action_rate_hz: policy rate (uitb trains at 20 Hz, its config's rate; evaluations default to the rate a
            user was trained at).
        body: arm build options.
        eye: eye camera placement; default: the paper's, with the size and field of view ``vision`` asks for.
        initial_qpos_noise_rad: uniform noise on the five joint angles at reset.
        initial_activation_max: activations start uniform in [0, this].
        start_posture_share: share of the episodes whose joint angles start drawn uniformly within
            ``start_posture_range_rad`` (joint name, e.g. ``"elv_angle"``: lower and upper angle) instead of at rest
            with ``initial_qpos_noise_rad``; a joint it does not name starts at rest.
        start_posture_toward_rest: the share of the way from each drawn angle back to rest (0: as drawn);
            training changes it over a run with :meth:`set_start_posture_toward_rest`.
    """

    metadata = {"render_modes": []}  # noqa: RUF012  (gymnasium declares it per instance)

    def __init__(
        self,
        task: str = "pointing",
        task_config: Any = None,
        *,
        vision: bool | VisionConfig = True,
        fovea: FoveaConfig | None = None,
        proprioception: bool | ProprioceptionConfig = True,
        tactile: bool | None = None,
        target: bool = False,
        target_relative_to: TargetFrame = "eye",
        target_fine_scale_m: float = 0.0,
        stateful: bool = True,
        control: ControlConfig = ControlConfig(),
        action_rate_hz: float = 20.0,
        body: BodyConfig = BodyConfig(),
        eye: EyeConfig | None = None,
        initial_qpos_noise_rad: float = 0.05,
        initial_activation_max: float = 0.05,
        start_posture_share: float = 0.0,
        start_posture_range_rad: Mapping[str, tuple[float, float]] | None = None,
        start_posture_toward_rest: float = 0.0,
    ):
        entry = task_entry(task)
        self.task_name = task
        self.task_config = task_config if task_config is not None else entry.config_class()
        if not isinstance(self.task_config, entry.config_class):
            raise TypeError(f"task_config for {task!r} must be a {entry.config_class.__name__}")
        self.control = control
        self.body_config = body
        self.initial_qpos_noise_rad = initial_qpos_noise_rad
        self.initial_activation_max = initial_activation_max
        self.start_posture_share = start_posture_share
        self._start_ranges = dict(start_posture_range_rad or {})
        self.start_posture_toward_rest = 0.0
        self.set_start_posture_toward_rest(start_posture_toward_rest)
        unknown = sorted(set(self._start_ranges) - set(INDEPENDENT_JOINTS))
        if unknown:
            raise ValueError(f"start_posture_range_rad names unknown joints: {unknown}; valid: {INDEPENDENT_JOINTS}")

        vision_config = entry.default_vision if vision is True else (vision or None)
        if eye is None:
            # The eye camera is what the vision config asks for (the paper's by default).
            eye = EyeConfig()
            if vision_config is not None:
                eye = dataclasses.replace(eye, width_px=vision_config.width_px, height_px=vision_config.height_px,
                                          fovy_deg=vision_config.fovy_deg)  # fmt: skip
            if fovea is not None:
                eye = dataclasses.replace(eye, fovea_px=(fovea.width_px, fovea.height_px),
                                          fovea_fovy_deg=fovea.fovy_deg)  # fmt: skip
        self.model = compile_cached(_scene, task, self.task_config, body, eye)
        timestep = self.model.opt.timestep
        self.substeps = round(1.0 / (action_rate_hz * timestep))
        if self.substeps < 1:
            raise ValueError(f"action_rate_hz {action_rate_hz} is faster than the physics ({1 / timestep:.0f} Hz)")
        self.control_period_s = self.substeps * timestep
        self._sampler: tuple[Callable[[float], None], int] | None = None
        self.physics: Physics = DataPhysics(self.model)

        body_landmarks = landmarks(body)
        self.task = entry.task_class(self.task_config, body_landmarks)
        self.task.bind(self.model)
        with_tactile = entry.default_tactile if tactile is None else tactile
        if not (self.task.needs_contacts or with_tactile):
            # Nothing in the scene can touch the arm: skip collision detection entirely.
            self.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT

        self.perceptions: list[Perception] = []
        if proprioception:
            config = proprioception if isinstance(proprioception, ProprioceptionConfig) else ProprioceptionConfig()
            self.perceptions.append(Proprioception(self.model, body_landmarks, config, BODY_PREFIX))
        if vision_config is not None:
            if (vision_config.width_px, vision_config.height_px) != (eye.width_px, eye.height_px):
                raise ValueError("vision and eye image sizes differ; set both to the same width_px and height_px")
            if vision_config.fovy_deg != eye.fovy_deg:
                raise ValueError("vision and eye fields of view differ; set both to the same fovy_deg")
            self.perceptions.append(Vision(self.model, vision_config, self.control_period_s))
        if fovea is not None:
            if eye.fovea_px != (fovea.width_px, fovea.height_px) or eye.fovea_fovy_deg != fovea.fovy_deg:
                raise ValueError("fovea and eye differ; set the eye's fovea_px and fovea_fovy_deg to the fovea's")
            self.perceptions.append(Fovea(self.model, fovea, self.control_period_s, BODY_PREFIX))
        if with_tactile:
            self.perceptions.append(Tactile(self.model, BODY_PREFIX))
        if target:
            self.perceptions.append(
                TargetPerception(self.model, self.task, target_relative_to, BODY_PREFIX, target_fine_scale_m)
            )
        # A task without stateful information (tracking, remote driving) adds no entry.
        if stateful and self.task.stateful_space().shape != (0,):
            self.perceptions.append(StatefulInformation(self.task))
        if not self.perceptions:
            raise ValueError("the observation is empty: enable at least one perception module")

        self.observation_space = spaces.Dict({p.key: p.space() for p in self.perceptions})
        self.action_space = spaces.Box(-1.0, 1.0, shape=(len(MUSCLES),), dtype=np.float32)

        actuators = [self.model.actuator(BODY_PREFIX + name).id for name in MUSCLES]
        self._ctrl = np.array(actuators)
        self._act = self.model.actuator_actadr[self._ctrl]
        # The excitation of the previous control step (the initial activations after a reset), for the
        # excitation-change cost, and that cost for the current step.
        self._previous_excitation = np.zeros(len(MUSCLES))
        self._change_cost = 0.0
        self._fingertip = self.model.site(BODY_PREFIX + FINGERTIP_SITE).id
        self._independent = [self.model.joint(BODY_PREFIX + joint_name(n)) for n in INDEPENDENT_JOINTS]
        self._couplings = self._joint_couplings()

    @property
    def data(self) -> mujoco.MjData:
        return self.physics.render_data()

    def _joint_couplings(self) -> list[tuple[int, int, np.ndarray]]:
        """(dependent qpos address, independent qpos address, polynomial) for each joint equality."""
        m = self.model
        couplings = []
        for eq in range(m.neq):
            if m.eq_type[eq] == mujoco.mjtEq.mjEQ_JOINT and m.eq_obj2id[eq] >= 0:
                dependent, independent = m.jnt_qposadr[m.eq_obj1id[eq]], m.jnt_qposadr[m.eq_obj2id[eq]]
                couplings.append((int(dependent), int(independent), m.eq_data[eq, :5].copy()))
        return couplings

    def set_start_posture_toward_rest(self, share: float) -> None:
        """From the next reset on, start the episodes away from rest ``share`` of the way back to rest."""
        if not 0.0 <= share <= 1.0:
            raise ValueError(f"start_posture_toward_rest is a share of the way to rest, 0 to 1, not {share}")
        self.start_posture_toward_rest = float(share)

    def _initial_posture(self) -> None:
        m, state, rng = self.model, self.physics.state, self.np_random
        # Drawn only when some episodes start away from rest, so that the others keep their seeded draws.
        away = bool(self.start_posture_share) and rng.random() < self.start_posture_share
        for name, joint in zip(INDEPENDENT_JOINTS, self._independent, strict=True):
            address = joint.qposadr[0]
            if away and name in self._start_ranges:
                drawn = rng.uniform(*self._start_ranges[name])
                angle = drawn + self.start_posture_toward_rest * (m.qpos0[address] - drawn)
            else:
                angle = m.qpos0[address] + rng.uniform(-self.initial_qpos_noise_rad, self.initial_qpos_noise_rad)
            state.qpos[address] = np.clip(angle, *m.jnt_range[joint.id])
        for dependent, independent, poly in self._couplings:
            x = state.qpos[independent] - m.qpos0[independent]
            state.qpos[dependent] = m.qpos0[dependent] + np.polynomial.polynomial.polyval(x, poly)
        state.act[self._act] = rng.uniform(0.0, self.initial_activation_max, size=len(self._act))
        self._previous_excitation = state.act[self._act].copy()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.physics.reset()
        self._initial_posture()
        self.task.reset(self.model, self.physics.state, self.np_random)
        self.physics.forward()
        for perception in self.perceptions:
            perception.reset(self.model, self.physics)
        return self._observe(), {}

    def apply_action(self, action: np.ndarray) -> float:
        """Write the muscle excitations for ``action``; return the neural effort."""
        state = self.physics.state
        excitation = muscle_excitation(np.asarray(action, dtype=np.float64), state.act[self._act], self.control.mode)
        effort = neural_effort(excitation)
        if self.control.excitation_change_weight:  # off by default: no work in the common step
            self._change_cost = self.control.excitation_change_weight * excitation_change(
                excitation, self._previous_excitation
            )
            self._previous_excitation = excitation
        state.ctrl[self._ctrl] = add_motor_noise(excitation, self.control.motor_noise_level, self.np_random)
        return effort

    def finish_step(self, effort: float):
        """Everything after the physics of one control step: task, reward, observation."""
        fingertip = self.physics.state.site_xpos[self._fingertip]
        outcome = self.task.step(self.model, self.physics.state, fingertip, self.control_period_s, self.np_random)
        effort_cost = self.control.effort_weight * effort
        reward = sum(outcome.reward_terms.values()) - effort_cost - self._change_cost
        info: dict[str, Any] = {f"reward_{name}": value for name, value in outcome.reward_terms.items()}
        info.update(effort=effort, effort_cost=effort_cost, excitation_change_cost=self._change_cost, **outcome.events)
        return self._observe(), float(reward), outcome.terminated, outcome.truncated, info

    def sample_physics(self, callback: Callable[[float], None] | None, interval_s: float = 0.01) -> None:
        """Have :meth:`step` call ``callback(elapsed_s)`` every ``interval_s`` (whole physics steps, at most that
        long) inside a control step, before its end; ``elapsed_s`` is the time since the step began. The physics
        runs as without it, so recording at a finer rate than the policy's changes nothing; ``None`` stops it."""
        if callback is None:
            self._sampler = None
            return
        every = math.floor(interval_s / self.model.opt.timestep + 1e-9)
        if every < 1:
            raise ValueError(f"interval_s {interval_s} is shorter than a physics step ({self.model.opt.timestep} s)")
        self._sampler = (callback, every)

    def step(self, action: np.ndarray):
        effort = self.apply_action(action)
        done = 0
        if self._sampler is not None:
            callback, every = self._sampler
            while done + every < self.substeps:
                self.physics.step(every)
                done += every
                callback(done * self.model.opt.timestep)
        self.physics.step(self.substeps - done)
        return self.finish_step(effort)

    def update_task_config(self, **changes: Any) -> None:
        """Change task parameters between episodes (used by training curricula)."""
        self.task_config = dataclasses.replace(self.task_config, **changes)
        self.task.config = self.task_config

    def _observe(self) -> dict[str, np.ndarray]:
        return {p.key: p.observe(self.model, self.physics) for p in self.perceptions}

    def close(self) -> None:
        for perception in self.perceptions:
            perception.close()
