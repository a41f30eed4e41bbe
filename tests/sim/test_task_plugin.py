"""A task from outside ``sim/tasks``: a fifth, toy task written as a folder in a plugin package and named in
``SIMUSER_TASK_PACKAGES`` gets its Gymnasium id, trains with its trial events counted, is described by
``python -m sim.tasks`` and is evaluated by its own evaluation, without a line changed outside its folder."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from sim.registration import TASK_PACKAGES

REPOSITORY = Path(__file__).parents[2]

#: The toy task's folder, ``toytasks/touch/``: touch a sphere in front of the shoulder.
TOUCH = {
    "__init__.py": '''
        """Touch a sphere, declared: ``task.py`` holds its config and task, ``evaluation.py`` its evaluation."""

        from sim.tasks.base import TaskEntry, TrialEvents
        from toytasks.touch.task import TouchConfig, TouchTask

        TASK = TaskEntry(
            config_class=TouchConfig,
            task_class=TouchTask,
            evaluation=f"{__name__}.evaluation:run_episodes",
            default_vision=None,
            default_tactile=False,
            trial_events=TrialEvents(success=("touched",), failure=("timeout",)),
            title="Touch a sphere",
            job_parameters=("sphere_radius_m",),
        )
    ''',
    "task.py": '''
        """Touch a sphere: a trial ends when the fingertip is inside it or after ``trial_timeout_s``."""

        from dataclasses import dataclass

        import mujoco
        import numpy as np
        from gymnasium import spaces

        from sim.bounds import bounded, check_bounds
        from sim.tasks.base import TaskStep


        @dataclass(frozen=True)
        class TouchConfig:
            """Touch a sphere in front of the shoulder."""

            sphere_radius_m: float = bounded(0.1, above=0, at_most=2)
            """Radius of the sphere."""
            forward_m: float = bounded(0.4, at_least=0, at_most=1)
            """How far in front of the shoulder its centre lies."""
            trial_timeout_s: float = bounded(0.2, above=0, at_most=10)
            """A trial without a touch ends after this long."""
            trials_per_episode: int = bounded(2, at_least=1, at_most=100)

            def __post_init__(self):
                check_bounds(self)


        class TouchTask:
            prefix = "touch/"
            needs_contacts = False

            def __init__(self, config, landmarks):
                self.config = config
                self.target_position = landmarks.shoulder + np.array([config.forward_m, 0.0, 0.0])
                self.target_radius_m = config.sphere_radius_m
                self.trials_done, self._trial_s = 0, 0.0

            @property
            def focus_point(self):
                return self.target_position

            def build(self):
                spec = mujoco.MjSpec()
                sphere = spec.worldbody.add_body(name="target", pos=self.target_position)
                sphere.add_geom(name="target", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[self.target_radius_m, 0, 0],
                                group=2, contype=0, conaffinity=0)
                return spec

            def bind(self, model):
                pass

            def reset(self, model, state, rng):
                self.trials_done, self._trial_s = 0, 0.0

            def step(self, model, state, fingertip, dt_s, rng):
                self._trial_s += dt_s
                distance = max(float(np.linalg.norm(fingertip - self.target_position)) - self.target_radius_m, 0.0)
                touched = distance == 0.0
                timeout = not touched and self._trial_s >= self.config.trial_timeout_s - 1e-9
                if touched or timeout:
                    self.trials_done, self._trial_s = self.trials_done + 1, 0.0
                events = {"touched": touched, "timeout": timeout, "distance_to_target_m": distance}
                done = self.trials_done >= self.config.trials_per_episode
                return TaskStep(reward_terms={"touch": -distance}, events=events, terminated=done)

            def stateful_space(self):
                return spaces.Box(-1.0, 1.0, shape=(0,), dtype=np.float32)

            def stateful_observation(self):
                return np.zeros(0, dtype=np.float32)
    ''',
    "evaluation.py": '''
        """Evaluating a touching user: a row per trial."""

        from sim.evaluation import EvaluationRun, TaskResults, effort_summary


        def run_episodes(run: EvaluationRun) -> TaskResults:
            recorder, events, task = run.step_recorder(), run.task.trial_events, run.env.task
            rows = []
            for episode in range(run.episodes):
                trial, onset, effort = 0, 0.0, 0.0
                for time_s, info in run.episode(episode):
                    recorder.record(episode, trial, time_s, task.target_position, task.target_radius_m)
                    if info is None:
                        continue
                    effort += info["effort"]
                    if events.ended(info):
                        rows.append({"episode": episode, "trial": trial, "touched": int(events.succeeded(info)),
                                     "trial_time_s": time_s - onset, "effort": effort})
                        trial, onset, effort = trial + 1, time_s, 0.0
                run.episode_done(episode + 1, run.episodes)
            touches = sum(row["touched"] for row in rows)
            summary = {"trials": len(rows), "success_rate": touches / len(rows), "touches": touches,
                       "effort": effort_summary(rows, run.steps, "trial")}
            return TaskResults(rows, recorder, run.episodes, summary)
    ''',
    "results.json": """
        {
          "trials": {
            "episode": "Episode index.",
            "trial": "Trial index within the episode.",
            "touched": "1 when the fingertip touched the sphere.",
            "trial_time_s": "Trial start to its end.",
            "effort": "Neural effort summed over the trial."
          },
          "trajectories": {},
          "summary": {"touches": "Trials that ended with a touch."},
          "optional_summary": {}
        }
    """,
}

#: Run in a child process with the plugin named: the env, a tiny training, an evaluation.
CHECKS = """
import json, sys
from pathlib import Path

import gymnasium
import numpy as np

import sim
from sim.config import PerceptionSettings, PPOSettings, RunConfig, TrainingSettings
from sim.evaluation import evaluate
from sim.tasks import TASKS, task_entry
from sim.training import train

out = Path(sys.argv[1])
env = gymnasium.make("sim/Touch-v0")
env.reset(seed=0)
_, reward, _, _, info = env.step(np.zeros(26, dtype=np.float32))
# A sphere around the whole arm: every step is a touch, so training's success rate is 1 if it reads the declaration.
config = RunConfig(
    task="touch",
    task_params={"sphere_radius_m": 2.0},
    perception=PerceptionSettings(target=True),
    ppo=PPOSettings(n_envs=2, n_steps=64, batch_size=64, n_epochs=1, net_arch=(32, 32), vector_features=32),
    training=TrainingSettings(total_steps=128, seed=0, checkpoint_every_steps=128),
)
train(config, out / "run")
metrics = [json.loads(line) for line in (out / "run" / "metrics.jsonl").read_text().splitlines()]
summary = evaluate(out / "run", out / "results", episodes=2, rate_hz=20, task_params={"sphere_radius_m": 0.1})
print(json.dumps({
    "tasks": sorted(TASKS),
    "env_id": task_entry("touch").env_id,
    "registered": "sim/Touch-v0" in gymnasium.registry,
    "info": sorted(info),
    "training_success_rate": metrics[-1]["success_rate"],
    "summary": summary,
}))
"""


@pytest.fixture(scope="module")
def plugin(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """A plugin package ``toytasks`` with the task folder ``touch/``, and the environment that names it."""
    root = tmp_path_factory.mktemp("plugin")
    folder = root / "toytasks" / "touch"
    folder.mkdir(parents=True)
    (root / "toytasks" / "__init__.py").write_text('"""Tasks from outside sim."""\n')
    for name, text in TOUCH.items():
        (folder / name).write_text(textwrap.dedent(text).lstrip())
    path = os.pathsep.join([str(root), str(REPOSITORY), os.environ.get("PYTHONPATH", "")])
    return {**os.environ, TASK_PACKAGES: "toytasks", "PYTHONPATH": path, "MUJOCO_GL": "egl"}


def run(env: dict[str, str], *args: str) -> str:
    done = subprocess.run([sys.executable, *args], env=env, cwd=REPOSITORY, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return done.stdout


@pytest.mark.slow
def test_a_plugin_task_registers_trains_and_is_evaluated_by_its_own_evaluation(
    plugin: dict[str, str], tmp_path: Path
) -> None:
    result = json.loads(run(plugin, "-c", CHECKS, str(tmp_path)).splitlines()[-1])
    assert result["tasks"] == ["choice_reaction", "device", "pointing", "remote_driving", "touch", "tracking"]
    assert result["env_id"] == "sim/Touch-v0" and result["registered"]
    assert {"touched", "timeout", "reward_touch", "effort"} <= set(result["info"])
    assert result["training_success_rate"] == 1.0
    summary = result["summary"]
    assert summary["task"] == "touch" and summary["task_params"]["sphere_radius_m"] == 0.1
    assert summary["trials"] == 4 and summary["touches"] <= 4  # two trials in each of two episodes
    rows = (tmp_path / "results" / "trials.csv").read_text().splitlines()
    assert rows[0] == "episode,trial,touched,trial_time_s,effort" and len(rows) == 5
    assert (tmp_path / "results" / "model.mjb").is_file() and (tmp_path / "results" / "report.html").is_file()


def test_python_m_sim_tasks_lists_the_plugin_task_with_its_parameters(plugin: dict[str, str]) -> None:
    described = {task["name"]: task for task in json.loads(run(plugin, "-m", "sim.tasks"))["tasks"]}
    touch = described["touch"]
    assert (touch["title"], touch["env_id"], touch["variants"], touch["takes_devices"]) == (
        "Touch a sphere", "sim/Touch-v0", [], False,
    )  # fmt: skip
    radius = touch["parameters"]["properties"]["sphere_radius_m"]
    assert radius == {
        "type": "number", "exclusiveMinimum": 0, "maximum": 2, "default": 0.1, "description": "Radius of the sphere.",
    }  # fmt: skip
    assert list(touch["job_parameters"]["properties"]) == ["sphere_radius_m"]
    assert set(described) == {"choice_reaction", "device", "pointing", "remote_driving", "touch", "tracking"}


def test_a_plugin_package_that_does_not_exist_is_named(plugin: dict[str, str]) -> None:
    done = subprocess.run([sys.executable, "-c", "import sim"], env={**plugin, TASK_PACKAGES: "nowhere"},
                          cwd=REPOSITORY, capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 1
    assert "SIMUSER_TASK_PACKAGES names 'nowhere', which is no importable package" in done.stderr
