import csv
import json
import math

import gymnasium
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim  # noqa: F401  (registers the environments)
from sim.body import landmarks
from sim.config import PerceptionSettings, load_config
from sim.env import SimUserEnv
from sim.evaluation import evaluate
from sim.tasks import task_entry
from sim.tasks.tracking.evaluation import F_MAX_HZ
from sim.tasks.tracking.task import SineMixture, TrackingConfig
from sim.training import Curriculum
from tests.sim.helpers import CONFIGS, random_rollout, tiny_trained_run

DT = 0.05


def make(**kwargs):
    env = SimUserEnv(task="tracking", **kwargs)
    env.reset(seed=3)
    return env


def step(env, fingertip):
    return env.task.step(env.model, env.physics.state, np.asarray(fingertip, dtype=float), DT, env.np_random)


def test_make_gives_depth_with_the_frame_from_100_ms_earlier():
    env = gymnasium.make("sim/Tracking-v0")
    assert set(env.observation_space.spaces) == {"proprioception", "vision"}
    assert env.observation_space["vision"].shape == (2, 80, 120)
    env.close()
    blind = gymnasium.make("sim/Tracking-v0", vision=False, target=True)
    # Target position and radius, then its velocity.
    assert blind.observation_space["target"].shape == (7,)


@pytest.mark.parametrize("vision", [True, False])
def test_passes_the_gymnasium_env_checker(vision):
    check_env(SimUserEnv(task="tracking", vision=vision, target=not vision), skip_render_check=True)


def test_same_seed_same_episode():
    def rollout(seed):
        env = SimUserEnv(task="tracking", vision=False, target=True)
        return np.array([obs["target"] for obs in random_rollout(env, seed, 20)])

    np.testing.assert_array_equal(rollout(4), rollout(4))
    assert not np.array_equal(rollout(4), rollout(5))


def test_reward_is_minus_the_distance_to_the_target_surface():
    env = make(vision=False)
    centre = env.task.target_position
    # The target moves during the step; aim at where it will be.
    upcoming = env.task.target_at(env.task.time_s + DT)
    outcome = step(env, upcoming + np.array([0.0, 0.0, 0.25]))
    assert outcome.reward_terms == {"tracking": pytest.approx(-0.20)}
    assert not outcome.events["inside_target"]
    inside = env.task.target_at(env.task.time_s + DT) + np.array([0.03, 0.0, 0.0])
    outcome = step(env, inside)
    assert outcome.reward_terms["tracking"] == 0.0 and outcome.events["inside_target"]
    assert outcome.events["distance_to_centre_m"] == pytest.approx(0.03)
    assert not np.allclose(env.task.target_position, centre)


def test_target_follows_its_sine_mixture_inside_the_plane():
    env = make(vision=False)
    task = env.task
    lateral, vertical = task.paths
    assert len(lateral.amplitudes) == 5
    assert np.all((lateral.amplitudes >= 1) & (lateral.amplitudes <= 5))
    assert np.all((vertical.frequencies_hz >= 0) & (vertical.frequencies_hz <= 0.5))
    centre = landmarks().shoulder + np.array([0.55, -0.10, 0.0])
    for n in range(1, 41):
        step(env, np.zeros(3))
        t = n * DT
        y = sum(a * math.sin(2 * math.pi * f * t + p) for a, f, p in
                zip(lateral.amplitudes, lateral.frequencies_hz, lateral.phases_rad, strict=True))  # fmt: skip
        z = sum(a * math.sin(2 * math.pi * f * t + p) for a, f, p in
                zip(vertical.amplitudes, vertical.frequencies_hz, vertical.phases_rad, strict=True))  # fmt: skip
        expected = centre + np.array([0.0, 0.3 * y / lateral.amplitudes.sum(), 0.3 * z / vertical.amplitudes.sum()])
        np.testing.assert_allclose(task.target_position, expected, atol=1e-12)
        np.testing.assert_allclose(env.physics.state.mocap_pos[task._mocap_id], expected)
        assert np.all(np.abs(task.target_position - centre) <= 0.3)
    # The velocity in the target perception is the path's derivative.
    h = 1e-6
    finite = (task.target_at(t + h) - task.target_at(t - h)) / (2 * h)
    np.testing.assert_allclose(task.target_details(), finite, atol=1e-6)


def test_sine_mixture_values():
    mixture = SineMixture(np.array([1.0, 3.0]), np.array([0.0, 0.25]), np.array([math.pi / 2, 0.0]))
    assert mixture.value(0.0) == pytest.approx(1 / 4)
    assert mixture.value(1.0) == pytest.approx((1 + 3) / 4)  # sin(π/2) for both
    assert mixture.rate(0.0) == pytest.approx(3 * 2 * math.pi * 0.25 / 4)


def test_zero_f_max_keeps_the_target_still_and_episodes_last_10_s():
    env = make(vision=False, task_config=TrackingConfig(f_max_hz=0.0))
    start = env.task.target_position.copy()
    for n in range(200):
        outcome = step(env, np.zeros(3))
        np.testing.assert_allclose(env.task.target_position, start)
        assert outcome.truncated == (n == 199) and not outcome.terminated


def test_curriculum_holds_the_target_then_raises_f_max():
    config = load_config(CONFIGS / "tracking.toml")
    assert config.task == "tracking" and config.perception.vision.history_s == 0.1
    curriculum = Curriculum(config.curriculum)
    for step_count, f_max in [(0, 0.0), (10_000_000, 0.0), (15_000_000, 0.0), (27_500_000, 0.25),
                              (40_000_000, 0.5), (60_000_000, 0.5)]:  # fmt: skip
        assert curriculum.params_at(step_count)["f_max_hz"] == pytest.approx(f_max)
    short = Curriculum(load_config(CONFIGS / "tracking_target.toml").curriculum)
    assert short.params_at(200_000)["f_max_hz"] == 0.0 and short.params_at(900_000)["f_max_hz"] == pytest.approx(0.25)


def test_config_rejects_nonsense():
    with pytest.raises(ValueError, match="amplitude"):
        TrackingConfig(amplitude_min=5, amplitude_max=1)
    with pytest.raises(ValueError, match="f_max_hz"):
        TrackingConfig(f_max_hz=-1)


@pytest.fixture(scope="module")
def briefly_trained(tmp_path_factory):
    perception = PerceptionSettings(target=True, target_relative_to="fingertip")
    return tiny_trained_run(tmp_path_factory, "tracking", {"episode_s": 1.0}, perception)


@pytest.mark.slow
def test_evaluation_writes_every_documented_file(briefly_trained, tmp_path):
    summary = evaluate(briefly_trained, tmp_path, episodes=4, rate_hz=20, seed=2)
    for name in ("trials.csv", "trajectories.npz", "model.mjb", "summary.json", "report.html", "report.pdf",
                 "plots/tracking_distance.svg", "plots/tracking_distance.png"):  # fmt: skip
        assert (tmp_path / name).is_file(), name
    assert not (tmp_path / "plots" / "movement_time.svg").exists()
    with open(tmp_path / "trials.csv") as file:
        rows = list(csv.DictReader(file))
    assert tuple(rows[0]) == task_entry("tracking").results.trial_columns
    assert [float(row["f_max_hz"]) for row in rows] == list(F_MAX_HZ)
    for row in rows:
        assert 0 <= float(row["inside_fraction"]) <= 1 and float(row["mean_distance_m"]) > 0
    trajectories = np.load(tmp_path / "trajectories.npz")
    steps = len(trajectories["time_s"])
    assert steps == 4 * 101  # the reset, then every 10 ms of 20 steps of 50 ms, per episode
    for key, width in [("qpos", 16), ("joint_angles_rad", 5), ("fingertip_m", 3), ("fingertip_velocity_m_per_s", 3),
                       ("activation", 26), ("target_m", 3)]:  # fmt: skip
        assert trajectories[key].shape == (steps, width), key
    for key in ("target_radius_m", "f_max_hz", "distance_to_centre_m", "episode", "trial"):
        assert trajectories[key].shape == (steps,), key
    np.testing.assert_allclose(
        trajectories["distance_to_centre_m"],
        np.linalg.norm(trajectories["fingertip_m"] - trajectories["target_m"], axis=1),
        rtol=1e-5,
    )
    model = mujoco.MjModel.from_binary_path(str(tmp_path / "model.mjb"))
    assert model.nq == trajectories["qpos"].shape[1]
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["task"] == "tracking" and saved["trials"] == 4 and saved["seed"] == 2
    assert saved["success_rate"] == pytest.approx(np.mean([float(row["inside_fraction"]) for row in rows]))
    assert set(saved["by_f_max_hz"]) == {"0.05", "0.25", "0.5", "1.0"}
    assert summary["headline"] == saved["headline"]
    assert "Time inside the target" in (tmp_path / "report.html").read_text()
