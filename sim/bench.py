"""``simuser bench``: throughput of the simulated user, measured in one run.

Every figure is printed as one JSON line. Ratios compare figures measured in this same run.
"""

from __future__ import annotations

import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import torch
from gymnasium import spaces

from sim.body import MUSCLES
from sim.config import DistillationSettings
from sim.env import SimUserEnv
from sim.perception import EYE_CAMERA, EYE_GEOM_GROUPS
from sim.rendering import CameraView, OffscreenRenderer
from sim.training import SimUserExtractor
from sim.vec_env import BatchVecEnv

TIMER_STAGES = (
    "STEP",
    "FORWARD",
    "POSITION",
    "VELOCITY",
    "ACTUATION",
    "CONSTRAINT",
    "ADVANCE",
    "POS_KINEMATICS",
    "POS_INERTIA",
    "POS_COLLISION",
    "POS_MAKE",
    "POS_PROJECT",
)


@dataclass(frozen=True)
class BenchConfig:
    seconds: float = 3.0
    """Measuring time of each figure."""
    vec_envs: int = 16
    """Simulations in the vectorised env."""
    rounds: int = 9
    """Alternating rounds of the figures that are compared (raw physics with one env, one env
    with the vectorised env), each ``seconds / 3`` long; each figure and ratio is the median over
    rounds. Short alternating rounds cancel the drift of a shared machine's speed."""


def _rate(step: Callable[[], int], seconds: float) -> float:
    """Calls of ``step`` (each returning how many env or physics steps it made) per second."""
    warm_up_until = time.perf_counter() + min(0.5, seconds / 4)
    while time.perf_counter() < warm_up_until:
        step()
    done, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        done += step()
    return done / elapsed


def _emit(metric: str, value: float, unit: str, **extra) -> None:
    print(json.dumps({"metric": metric, "value": round(value, 3), "unit": unit, **extra}), flush=True)


def _env_stepper(env: SimUserEnv, rng: np.random.Generator) -> Callable[[], int]:
    env.reset(seed=0)
    actions = rng.uniform(-1, 1, size=(64, len(MUSCLES))).astype(np.float32)
    counter = iter(range(1 << 62))

    def step() -> int:
        *_, terminated, truncated, _ = env.step(actions[next(counter) % len(actions)])
        if terminated or truncated:
            env.reset()
        return 1

    return step


def run(config: BenchConfig = BenchConfig()) -> None:
    rng = np.random.default_rng(0)
    cores = len(os.sched_getaffinity(0))

    # Raw physics of the compiled pointing model, as the env configures it, under controls that
    # change every control step like the env's; alternated with the env so both see the same machine.
    env = SimUserEnv(vision=False)
    model, data = env.model, mujoco.MjData(env.model)
    excitations = rng.uniform(0, 1, size=(64, model.nu))
    counter = iter(range(1 << 62))

    def physics_step() -> int:
        data.ctrl[:] = excitations[next(counter) % len(excitations)]
        mujoco.mj_step(model, data, nstep=env.substeps)
        return env.substeps

    env_step = _env_stepper(env, rng)
    raws, singles = [], []
    for _ in range(config.rounds):
        raws.append(_rate(physics_step, config.seconds / 3))
        singles.append(_rate(env_step, config.seconds / 3))
    raw, single = statistics.median(raws), statistics.median(singles)
    _emit("raw_physics_steps_per_s", raw, "steps/s", target=13000, nq=model.nq, nu=model.nu, ntendon=model.ntendon)
    steps = max(data.timer[mujoco.mjtTimer.mjTIMER_STEP].number, 1)
    step_total = data.timer[mujoco.mjtTimer.mjTIMER_STEP].duration
    breakdown = {}
    for stage in TIMER_STAGES:
        timer = data.timer[getattr(mujoco.mjtTimer, f"mjTIMER_{stage}")]
        breakdown[stage.lower()] = {
            "us_per_step": round(timer.duration / steps * 1e6, 3),
            "fraction_of_step": round(timer.duration / step_total, 4) if step_total else 0.0,
        }
    print(json.dumps({"metric": "physics_timer_breakdown", "value": breakdown}), flush=True)
    bound = raw / env.substeps
    _emit("env_steps_per_s_no_vision", single, "steps/s", action_rate_hz=1 / env.control_period_s,
          raw_bound=round(bound, 1), fraction_of_bound=round(single / bound, 3), target_fraction=0.85)  # fmt: skip

    vision_env = SimUserEnv()
    renderer = OffscreenRenderer(
        vision_env.model,
        CameraView(EYE_CAMERA, 120, 80, EYE_GEOM_GROUPS, rgb=False, depth=True),
    )
    vision_env.reset(seed=0)

    def render() -> int:
        renderer.render(vision_env.model, vision_env.data)
        return 1

    _emit("eye_depth_frames_per_s", _rate(render, config.seconds), "frames/s", width=120, height=80, target=1000)
    renderer.close()
    with_vision = _rate(_env_stepper(vision_env, rng), config.seconds)
    _emit("env_steps_per_s_depth_vision", with_vision, "steps/s", action_rate_hz=1 / vision_env.control_period_s,
          target=250)  # fmt: skip
    vision_env.close()

    vec = BatchVecEnv([lambda: SimUserEnv(vision=False) for _ in range(config.vec_envs)])
    vec.seed(0)
    vec.reset()
    vec_actions = rng.uniform(-1, 1, size=(config.vec_envs, len(MUSCLES))).astype(np.float32)

    def vec_step() -> int:
        vec.step(vec_actions)
        return config.vec_envs

    singles, vecs = [], []
    for _ in range(config.rounds):
        singles.append(_rate(env_step, config.seconds / 3))
        vecs.append(_rate(vec_step, config.seconds / 3))
    ratios = [v / s for v, s in zip(vecs, singles, strict=True)]
    _emit(
        "vec_env_steps_per_s_no_vision",
        statistics.median(vecs),
        "steps/s",
        envs=config.vec_envs,
        cores=cores,
        one_env_steps_per_s=round(statistics.median(singles), 1),
        ratio_to_one_env=round(statistics.median(ratios), 3),
        ratios=[round(r, 3) for r in ratios],
        target_ratio=1.7,
    )
    vec.close()
    env.close()
    _shared_eyes(config, rng)
    _cnn_gradient_steps(config, rng)


def _alternating_rates(
    steps: dict[bool, Callable[[], int]], config: BenchConfig
) -> tuple[dict[bool, list[float]], list[float]]:
    """Each alternative's rate in ``config.rounds`` alternating rounds of ``seconds / 3``, and each round's ratio of
    the ``True`` alternative to the ``False`` one."""
    rates: dict[bool, list[float]] = {alternative: [] for alternative in steps}
    for _ in range(config.rounds):
        for alternative, step in steps.items():
            rates[alternative].append(_rate(step, config.seconds / 3))
    return rates, [a / b for a, b in zip(rates[True], rates[False], strict=True)]


def _shared_eyes(config: BenchConfig, rng: np.random.Generator) -> None:
    """Steps/s of a vectorised env with depth vision whose eyes draw in one GL context (the default) against
    one context each, in alternating rounds."""
    envs = min(config.vec_envs, 8)
    actions = rng.uniform(-1, 1, size=(envs, len(MUSCLES))).astype(np.float32)
    vecs = {share: BatchVecEnv([SimUserEnv for _ in range(envs)], share_eye=share) for share in (True, False)}
    for vec in vecs.values():
        vec.seed(0)
        vec.reset()

    def stepper(vec: BatchVecEnv) -> Callable[[], int]:
        def step() -> int:
            vec.step(actions)
            return envs

        return step

    rates, ratios = _alternating_rates({share: stepper(vec) for share, vec in vecs.items()}, config)
    _emit(
        "vec_env_steps_per_s_depth_vision_shared_eye",
        statistics.median(rates[True]),
        "steps/s",
        envs=envs,
        separate_eyes_steps_per_s=round(statistics.median(rates[False]), 1),
        ratio_to_separate_eyes=round(statistics.median(ratios), 3),
        ratios=[round(r, 3) for r in ratios],
    )
    for vec in vecs.values():
        vec.close()


def _cnn_gradient_steps(config: BenchConfig, rng: np.random.Generator) -> None:
    """Gradient steps/s of a seeing student's network (both views in colour and depth, as the shipped pointing
    student's; a batch of distillation's size) with its images channels-last (the default) against the
    default layout, in alternating rounds, on one thread."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    shapes = {"vision": (4, 80, 120), "fovea": (4, 64, 64), "proprioception": (48,)}
    space = spaces.Dict({key: spaces.Box(-1.0, 1.0, shape=shape, dtype=np.float32) for key, shape in shapes.items()})
    batch_size = DistillationSettings().batch_size
    batch = {key: torch.as_tensor(rng.uniform(-1, 1, (batch_size, *shape)), dtype=torch.float32)
             for key, shape in shapes.items()}  # fmt: skip
    labels = torch.zeros(batch_size, len(MUSCLES))

    def stepper(channels_last: bool) -> Callable[[], int]:
        torch.manual_seed(0)
        features = SimUserExtractor(space, cnn_head="keypoints", channels_last=channels_last)
        network = torch.nn.Sequential(features, torch.nn.Linear(features.features_dim, len(MUSCLES)))
        optimiser = torch.optim.Adam(network.parameters(), lr=1e-4)

        def step() -> int:
            loss = torch.nn.functional.mse_loss(network(batch), labels)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            return 1

        return step

    rates, ratios = _alternating_rates({layout: stepper(layout) for layout in (True, False)}, config)
    torch.set_num_threads(threads)
    _emit(
        "cnn_gradient_steps_per_s",
        statistics.median(rates[True]),
        "steps/s",
        batch=batch_size,
        views="vision 4x80x120, fovea 4x64x64",
        default_layout_steps_per_s=round(statistics.median(rates[False]), 2),
        ratio_to_default_layout=round(statistics.median(ratios), 3),
        ratios=[round(r, 3) for r in ratios],
    )


# -- training throughput ----------------------------------------------------------------------
@dataclass(frozen=True)
class Arrangement:
    name: str
    trainings: int
    threads: int | None
    """``--threads`` of each training; None: the default, every core."""


TRAINING_ARRANGEMENTS = (
    Arrangement("one training, every core", 1, None),
    Arrangement("two trainings, every core each", 2, None),
    Arrangement("two trainings, one thread each", 2, 1),
)


def _steady_rate(metrics: Path) -> tuple[float, int]:
    """Env steps/s between the first and the last logged rollout (start-up left out), and the
    rollouts this spans."""
    records = [json.loads(line) for line in metrics.read_text().splitlines() if line.strip()]
    if len(records) < 3:
        raise ValueError(
            f"{metrics.parent.name}: fewer than 3 rollouts logged in the time given; measure for longer (--seconds)"
        )
    first, last = records[0], records[-1]
    return (last["step"] - first["step"]) / (last["time_s"] - first["time_s"]), len(records) - 1


def run_training(config_path: Path, seconds: float) -> None:
    """Training throughput (env steps/s including PPO updates) of ``config_path`` for
    ``seconds`` in each :data:`TRAINING_ARRANGEMENTS`, one after the other in this run; the
    ratio compares each arrangement's total with one training alone."""
    from sim.config import load_config

    cores = len(os.sched_getaffinity(0))
    alone = None
    # A student's config distils from its teacher (steps/s with the eye rendering and the student's updates).
    distillation = load_config(config_path).distillation
    command = ["train"] if distillation is None else ["distill", distillation.teacher]
    with tempfile.TemporaryDirectory(prefix="simuser-bench-") as scratch:
        for index, arrangement in enumerate(TRAINING_ARRANGEMENTS):
            runs = [Path(scratch) / f"{index}-{n}" for n in range(arrangement.trainings)]
            threads = [] if arrangement.threads is None else ["--threads", str(arrangement.threads)]
            processes = [
                subprocess.Popen(
                    [sys.executable, "-m", "simuser", *command, str(config_path), "--out", str(run), *threads],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.PIPE,
                    text=True,
                )
                for run in runs
            ]
            time.sleep(seconds)
            for process in processes:
                process.send_signal(signal.SIGTERM)
            for process in processes:
                _, errors = process.communicate(timeout=120)
                if process.returncode != 0:
                    raise RuntimeError(f"training failed: {errors.strip().splitlines()[-1:]}")
            rates = [_steady_rate(run / "metrics.jsonl") for run in runs]
            total = sum(rate for rate, _ in rates)
            alone = alone or total
            _emit(
                "training_env_steps_per_s",
                total,
                "steps/s",
                arrangement=arrangement.name,
                config=config_path.name,
                command=command[0],
                cores=cores,
                per_training=[round(rate, 1) for rate, _ in rates],
                rollouts=[count for _, count in rates],
                ratio_to_one_training=round(total / alone, 3),
            )
