import csv
import json
import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim  # noqa: F401  (registers the environments)
from sim.assets import button_panel
from sim.body import landmarks
from sim.config import PerceptionSettings
from sim.env import SimUserEnv
from sim.evaluation import evaluate
from sim.tasks import task_entry
from sim.tasks.choice_reaction.task import BUTTON_COLOURS, ChoiceReactionConfig, new_presses
from tests.sim.helpers import random_rollout, shipped_observations, tiny_trained_run

DT = 0.05


def still_env(config=None, **kwargs):
    env = SimUserEnv(task="choice_reaction", task_config=config, vision=False, initial_qpos_noise_rad=0,
                     initial_activation_max=0, **kwargs)  # fmt: skip
    env.reset(seed=0)
    return env


def press(env, forces):
    """One task step with the buttons' touch sensors reading ``forces`` (N)."""
    state = env.physics.state
    state.sensordata[env.task._touch] = forces
    return env.task.step(env.model, state, env.task.target_position + np.array([-0.1, 0.0, 0.0]), DT, env.np_random)


def answer(env):
    """Release every button, then press the one the screen shows."""
    press(env, np.zeros(4))
    forces = np.zeros(4)
    forces[env.task.stimulus] = 2.0
    return press(env, forces)


def test_make_gives_rgb_touch_and_the_stimuli_left():
    env = gymnasium.make("sim/ChoiceReaction-v0")
    assert set(env.observation_space.spaces) == {"proprioception", "vision", "tactile", "stateful"}
    assert env.observation_space["vision"].shape == (3, 80, 120)
    assert env.observation_space["stateful"].shape == (1,)
    assert not env.unwrapped.model.opt.disableflags & 1  # contacts stay on
    env.close()


@pytest.mark.parametrize("vision", [True, False])
def test_passes_the_gymnasium_env_checker(vision):
    check_env(SimUserEnv(task="choice_reaction", vision=vision, target=not vision), skip_render_check=True)


def test_same_seed_same_episode():
    def rollout(seed):
        env = SimUserEnv(task="choice_reaction", vision=False, target=True)
        observations = random_rollout(env, seed, 15)
        out = [next(observations)["proprioception"]]
        stimuli = [env.task.stimulus]
        out += [obs["proprioception"] for obs in observations]
        for _ in range(9):
            answer(env)
            stimuli.append(env.task.stimulus)
        return np.array(out), stimuli

    (first, stimuli), (second, again) = rollout(4), rollout(4)
    np.testing.assert_array_equal(first, second)
    assert stimuli == again and len(set(stimuli)) > 1
    assert rollout(5)[1] != stimuli


def test_press_needs_a_rising_force_above_the_threshold():
    held = np.zeros(4, dtype=bool)
    pressed, held = new_presses(np.array([0.0, 0.99, 0.0, 0.0]), held, 1.0)
    assert pressed == -1 and not held.any()
    pressed, held = new_presses(np.array([0.0, 1.2, 0.0, 1.5]), held, 1.0)
    assert pressed == 3 and list(held) == [False, True, False, True]  # the stronger of two
    pressed, held = new_presses(np.array([0.0, 2.0, 0.0, 2.0]), held, 1.0)
    assert pressed == -1  # still held: no new press


def test_only_the_pressed_button_above_the_threshold_counts():
    env = still_env()
    target = env.task.stimulus
    forces = np.zeros(4)
    forces[target] = 0.9  # below 1 N
    outcome = press(env, forces)
    assert outcome.events["pressed_button"] == -1 and not outcome.events["hit"]
    assert outcome.reward_terms["choice_reaction"] < 0
    forces[target] = 1.1
    outcome = press(env, forces)
    assert outcome.events["hit"] and outcome.events["pressed_button"] == target and outcome.events["new_target"]
    assert outcome.reward_terms["choice_reaction"] == 8.0
    # After a release, a press of another button ends the trial as an error, without the bonus.
    press(env, np.zeros(4))
    forces = np.zeros(4)
    forces[(env.task.stimulus + 1) % 4] = 3.0
    outcome = press(env, forces)
    assert outcome.events["wrong_press"] and not outcome.events["hit"] and outcome.events["new_target"]
    assert outcome.reward_terms["choice_reaction"] < 0


def test_reward_outside_is_eq_7_of_the_distance_to_the_button_centre():
    env = still_env()
    face = env.task.target_position.copy()
    state = env.physics.state
    state.sensordata[env.task._touch] = 0.0
    outcome = env.task.step(env.model, state, face + np.array([-0.2, 0.0, 0.0]), DT, env.np_random)
    assert outcome.reward_terms["choice_reaction"] == pytest.approx((math.exp(-2) - 1) / 10)
    np.testing.assert_allclose(outcome.events["distance_to_target_m"], 0.2)


def test_screen_shows_the_stimulus_colour_and_buttons_sit_in_a_row():
    env = still_env()
    task = env.task
    screen = env.model.geom("choice_reaction/panel/screen").id
    np.testing.assert_allclose(env.model.geom_rgba[screen], list(BUTTON_COLOURS.values())[task.stimulus])
    faces = task.button_faces
    np.testing.assert_allclose(np.diff(faces[:, 1]), -0.12)  # left to right, 12 cm apart
    row = landmarks().shoulder + np.array([0.5, -0.1, -0.15])
    np.testing.assert_allclose(faces.mean(axis=0)[1:], row[1:])
    for index in range(4):
        cap = env.data.geom(f"choice_reaction/panel/cap_{index}")
        np.testing.assert_allclose(cap.xpos - np.array([button_panel.CAP_HALF_THICKNESS_M, 0, 0]), faces[index],
                                   atol=1e-9)  # fmt: skip


def test_a_real_push_on_a_button_reads_on_its_sensor_only_and_presses_above_1_n():
    """Put button 1 in front of the resting fingertip, overlapping it by ``overlap``: the contact
    pushes the button in and the touch sensors see it."""
    resting = still_env()
    tip = resting.data.site_xpos[resting._fingertip] - landmarks().shoulder
    face_offset = button_panel.cap_face_offset_m(ChoiceReactionConfig().button_travel_m)

    def first_step(overlap_m):
        config = ChoiceReactionConfig(panel_offset_forward_m=tip[0] + 0.008 - overlap_m + face_offset,
                                      panel_offset_right_m=-(tip[1] - 0.06), panel_offset_up_m=tip[2])  # fmt: skip
        env = still_env(config, tactile=True)
        obs, _, _, _, info = env.step(np.zeros(26, dtype=np.float32))
        return env, obs, info

    env, obs, info = first_step(0.002)
    forces = env.task.button_forces_n
    assert 0.2 < forces[1] < 1.0 and forces[[0, 2, 3]].tolist() == [0, 0, 0]
    assert obs["tactile"][0] == pytest.approx(forces[1], rel=1e-6)
    assert env.task.button_depths_m(env.physics.state)[1] > 0.001  # the spring gave way
    assert info["pressed_button"] == -1
    env, obs, info = first_step(0.012)
    assert env.task.button_forces_n[1] > 1.0 and info["pressed_button"] == 1
    assert info["hit"] == (info["stimulus"] == 1) and info["wrong_press"] == (info["stimulus"] != 1)


def test_episode_ends_after_ten_stimuli_and_counts_them_down():
    env = still_env()
    assert env.task.stateful_observation()[0] == pytest.approx(1.0)
    for n in range(10):
        outcome = answer(env)
        assert outcome.events["hit"] and outcome.terminated == (n == 9)
    assert env.task.stateful_observation()[0] == pytest.approx(-1.0)


def test_timeout_after_four_seconds():
    env = still_env()
    for n in range(80):
        outcome = press(env, np.zeros(4))
        assert outcome.events["timeout"] == (n == 79)
    assert outcome.events["new_target"]


def test_config_rejects_nonsense():
    with pytest.raises(ValueError, match="overlap"):
        ChoiceReactionConfig(button_spacing_m=0.05)
    with pytest.raises(ValueError, match="press_force_n"):
        ChoiceReactionConfig(press_force_n=0)


@pytest.fixture(scope="module")
def briefly_trained(tmp_path_factory):
    perception = PerceptionSettings(target=True, target_relative_to="fingertip", tactile=True)
    task_params = {"stimuli_per_episode": 2, "trial_timeout_s": 0.5}
    return tiny_trained_run(tmp_path_factory, "choice_reaction", task_params, perception)


@pytest.mark.slow
def test_evaluation_writes_every_documented_file(briefly_trained, tmp_path):
    summary = evaluate(briefly_trained, tmp_path, episodes=2, rate_hz=20, seed=1)
    for name in ("trials.csv", "trajectories.npz", "model.mjb", "summary.json", "report.html", "report.pdf",
                 "plots/reaction_times.svg", "plots/reaction_times.png"):  # fmt: skip
        assert (tmp_path / name).is_file(), name
    with open(tmp_path / "trials.csv") as file:
        rows = list(csv.DictReader(file))
    assert tuple(rows[0]) == task_entry("choice_reaction").results.trial_columns and len(rows) == 4
    for row in rows:
        assert row["colour"] == list(BUTTON_COLOURS)[int(row["stimulus"])]
        assert row["correct"] in ("0", "1") and 0 < float(row["trial_time_s"]) <= 0.5 + 1e-6
        assert (row["reaction_time_s"] == "") == (row["pressed"] == "-1")
    trajectories = np.load(tmp_path / "trajectories.npz")
    steps = len(trajectories["time_s"])
    for key, width in [("qpos", 20), ("fingertip_m", 3), ("activation", 26), ("target_m", 3),
                       ("button_force_n", 4), ("button_depth_m", 4)]:  # fmt: skip
        assert trajectories[key].shape == (steps, width), key
    assert trajectories["stimulus"].dtype == np.int32 and set(trajectories["trial"]) == {0, 1}
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["task"] == "choice_reaction" and saved["trials"] == 4
    assert saved["success_rate"] == sum(int(row["correct"]) for row in rows) / 4
    assert saved["timeouts"] + saved["wrong_presses"] + saved["correct"] == 4
    assert summary["headline"] == saved["headline"]


@pytest.mark.parametrize(("name", "entries"), [
    ("choice_reaction", {"proprioception", "vision", "tactile", "stateful"}),
    ("choice_reaction_target", {"proprioception", "target", "tactile", "stateful"}),
])  # fmt: skip
def test_shipped_configs_give_the_documented_observations(name, entries):
    assert shipped_observations(name) == ("choice_reaction", entries)
