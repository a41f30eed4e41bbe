"""Interactive elements of an uploaded device: found by name, refused when malformed, pressed and read in the
device task, and operated by a shipped user."""

import json
import math

import mujoco
import numpy as np
import pytest

from sim.devices import DeviceRejected, validate_device
from sim.env import SimUserEnv
from sim.evaluation import evaluate
from sim.tasks.device import DeviceTaskConfig
from sim.tasks.pointing.task import shaped_reward
from sim.training import train
from tests.sim import device_models

#: The panel's row faces the user 50 cm ahead, 10 cm right of and 15 cm below the shoulder (the paper's layout).
PANEL_POSITION_M = (0.5, -0.1, -0.15)


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def device_env(tmp_path, mjcf: str, **params) -> SimUserEnv:
    config = DeviceTaskConfig(device_path=str(write(tmp_path, "device.xml", mjcf)), **params)
    env = SimUserEnv("device", config, vision=False, target=True, target_relative_to="fingertip")
    env.reset(seed=0)
    return env


def untrained_device_user(tmp_path, device, trials_per_episode):
    """A run of the device task's choice reaction on ``device``, trained 0 steps from the shipped choice-reaction
    user (its policy unchanged)."""
    from sim.config import load_config

    config = write(tmp_path, "config.toml", f"""
task = "device"
[task_params]
goal = "choice_reaction"
device_path = "{device}"
device_position_m = {list(PANEL_POSITION_M)}
trials_per_episode = {trials_per_episode}
[perception]
tactile = true
target = true
target_relative_to = "fingertip"
[training]
total_steps = 0
init_from = "choice_reaction"
""")  # fmt: skip
    train(load_config(config), tmp_path / "run")


def test_the_summary_lists_the_elements_by_kind_with_their_joints_and_ranges():
    summary = validate_device("panel.xml", device_models.button_panel().encode())
    assert [(e.name, e.kind) for e in summary.elements] == [
        ("button_0", "button"), ("button_1", "button"), ("button_2", "button"), ("button_3", "button"),
        ("display_stimulus", "display"),
    ]  # fmt: skip
    assert summary.elements[0].range == (0.0, 0.01) and summary.elements[0].stiffness == 150.0
    stick = validate_device("stick.xml", device_models.stick_panel().encode()).elements
    assert [(e.name, e.kind, e.joints) for e in stick] == [("stick_left", "stick", ("stick_left_x", "stick_left_y"))]
    assert stick[0].range == pytest.approx((-math.radians(25), math.radians(25)))
    assert summary.to_dict()["elements"][4] == {
        "name": "display_stimulus", "kind": "display", "joints": [], "range": [0.0, 0.0], "stiffness": 0.0
    }  # fmt: skip


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('range="0 0.01" stiffness="150"', 'stiffness="150"', "'button_2' is a push button .* without a range"),
        ('stiffness="150" ', "", "'button_2' is a push button without a return spring"),
        ('type="slide" axis="1 0 0" range="0 0.01"', 'type="hinge" axis="1 0 0" range="0 10"',
         "'button_2' is a hinge joint, but a name starting with 'button' makes it a push button"),
    ],
)  # fmt: skip
def test_a_malformed_button_is_refused_naming_it_and_what_it_lacks(old, new, message):
    mjcf = device_models.button_panel()
    marker = '<joint name="button_2"'
    start = mjcf.index(marker)
    end = mjcf.index("/>", start) + 2
    assert old in mjcf[start:end]
    mjcf = mjcf[:start] + mjcf[start:end].replace(old, new) + mjcf[end:]
    with pytest.raises(DeviceRejected, match=message):
        validate_device("panel.xml", mjcf.encode())


def test_a_stick_without_limits_or_without_its_second_hinge_is_refused():
    unlimited = device_models.stick_panel().replace('range="-25 25" stiffness="0.05" damping="0.01"/>\n      <body',
                                                    'stiffness="0.05" damping="0.01"/>\n      <body', 1)  # fmt: skip
    with pytest.raises(DeviceRejected, match=r"'stick_left_x' is a thumb stick .* without a range"):
        validate_device("stick.xml", unlimited.encode())
    one_hinge = device_models.stick_panel().replace('name="stick_left_y"', 'name="stick_left_z"')
    with pytest.raises(DeviceRejected, match="'stick_left_z' is a hinge joint named stick\\*"):
        validate_device("stick.xml", one_hinge.encode())


def _press_step(env, travel_fraction=None, force_n=None, button=0):
    """One task step's events with button ``button``'s travel or touch force written in (a scripted fingertip)."""
    return _press(env, travel_fraction, force_n, button).events


def _press(env, travel_fraction=None, force_n=None, button=0):
    task, state = env.task, env.physics.state
    pushed = task.buttons[button]
    state.qpos[pushed.qpos[0]] = (travel_fraction or 0.0) * pushed.element.range[1]
    mujoco.mj_forward(env.model, env.physics.data)
    if force_n is not None:
        state.sensordata[pushed.zone_sensor] = force_n
    fingertip = state.site_xpos[env._fingertip]
    return task.step(env.model, state, fingertip, env.control_period_s, env.np_random)


@pytest.mark.parametrize("detection", ["travel", "force"])
def test_a_press_registers_only_past_its_threshold_and_only_for_the_pressed_button(tmp_path, detection):
    env = device_env(tmp_path, device_models.button_panel(), goal="press_sequence",
                     sequence=("button_1", "button_2"), trials_per_episode=2, press_detection=detection,
                     press_travel_fraction=0.6, press_force_n=2.0)  # fmt: skip
    below, above = ({"travel_fraction": 0.5}, {"travel_fraction": 0.7}) if detection == "travel" else (
        {"force_n": 1.5}, {"force_n": 2.5})  # fmt: skip
    assert env.task.target_element.element.name == "button_1"
    events = _press_step(env, button=1, **below)
    assert (events["pressed_button"], events["hit"], events["wrong_press"]) == (-1, False, False)
    events = _press_step(env, button=1, **above)
    assert env.task.buttons[events["pressed_button"]].element.name == "button_1" and events["hit"]
    # Held down, it does not press again; the next trial wants button_2, and button_3 is a wrong press.
    assert _press_step(env, button=1, **above)["pressed_button"] == -1
    _press_step(env, button=1)
    events = _press_step(env, button=3, **above)
    assert env.task.buttons[events["pressed_button"]].element.name == "button_3"
    assert events["wrong_press"] and not events["hit"]


@pytest.mark.parametrize("penalty", [0.0, 3.0])
def test_a_wrong_press_costs_the_configured_penalty_and_a_right_one_pays_the_bonus(tmp_path, penalty):
    env = device_env(tmp_path, device_models.button_panel(), goal="press_sequence", trials_per_episode=2,
                     sequence=("button_1", "button_2"), wrong_press_penalty=penalty)  # fmt: skip
    fingertip = env.physics.state.site_xpos[env._fingertip]
    distance = np.linalg.norm(fingertip - env.task.element_point(env.task.target_element, env.physics.state))
    wrong = _press(env, travel_fraction=1.0, button=3)
    assert wrong.events["wrong_press"]
    assert wrong.reward_terms["device"] == pytest.approx(shaped_reward(float(distance), 10.0) - penalty)
    _press(env, button=3)  # released
    right = _press(env, travel_fraction=1.0, button=2)
    assert right.events["hit"] and right.reward_terms["device"] == 8.0


def test_a_slider_reads_its_position_and_a_held_value_succeeds(tmp_path):
    env = device_env(tmp_path, device_models.slider_panel(travel_m=0.1), goal="set_value", target_values=(0.25,),
                     value_tolerance=0.05, hold_time_s=0.1)  # fmt: skip
    task, state = env.task, env.physics.state
    slider = task.target_element
    assert slider.element.name == "slider_volume"
    start = task.element_point(slider, state).copy()
    state.qpos[slider.qpos[0]] = 0.025
    mujoco.mj_forward(env.model, env.physics.data)
    assert slider.value(state) == pytest.approx([0.25])
    # The handle moved 2.5 cm to the right (-y) with it, and the user perceives it there.
    assert task.element_point(slider, state) - start == pytest.approx([0, -0.025, 0], abs=1e-6)
    fingertip = state.site_xpos[env._fingertip]
    events = [task.step(env.model, state, fingertip, 0.05, env.np_random).events for _ in range(2)]
    assert [e["hit"] for e in events] == [False, True] and events[0]["value_error"] == pytest.approx(0.0)


def test_a_stick_reads_its_tilt_as_fractions_of_its_range(tmp_path):
    env = device_env(tmp_path, device_models.stick_panel(), goal="hold_stick", directions_deg=(90.0,))
    task, state = env.task, env.physics.state
    stick = task.target_element
    state.qpos[stick.qpos[1]] = math.radians(20)
    assert stick.value(state) == pytest.approx([0.0, 0.8])
    assert task.value_error(state) == pytest.approx([0.0, 0.0], abs=1e-9)


def test_a_goal_on_elements_the_device_lacks_is_refused_listing_those_it_has(tmp_path):
    with pytest.raises(ValueError, match=r"no button named 'button_9' .* it has: button_0, button_1"):
        device_env(tmp_path, device_models.button_panel(), sequence=("button_9",), sequence_length=1,
                   trials_per_episode=1)  # fmt: skip
    with pytest.raises(ValueError, match="goal 'set_value' needs a slider or knob or switch"):
        device_env(tmp_path, device_models.button_panel(), goal="set_value")


def test_the_fingertip_really_pushes_a_button_in_the_scene(tmp_path):
    """Real contacts: the buttons collide with the fingertip, not with the board they stand on."""
    env = device_env(tmp_path, device_models.button_panel(), goal="choice_reaction")
    model = env.model
    caps = [model.geom(f"device/device/button_{i}_cap").id for i in range(4)]
    board = model.geom("device/device/board").id
    pad = model.geom("user/fingertip_pad").id
    collide = lambda a, b: bool(  # noqa: E731
        model.geom_contype[a] & model.geom_conaffinity[b] or model.geom_contype[b] & model.geom_conaffinity[a]
    )
    assert all(collide(pad, cap) for cap in caps) and collide(pad, board)
    assert not any(collide(board, cap) for cap in caps)
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT == 0


def test_the_shipped_choice_reaction_user_presses_a_panel_laid_out_like_its_own(tmp_path):
    """The mechanism end to end: an uploaded panel with the paper's layout (a row, 12 cm apart, 3 cm buttons) and
    the shipped user started on it unchanged; its presses are real contacts past the travel threshold."""
    row = [(0.18, 0.0), (0.06, 0.0), (-0.06, 0.0), (-0.18, 0.0)]
    device = write(tmp_path, "row.xml", device_models.button_panel(row, radius_m=0.03))
    untrained_device_user(tmp_path, device, 10)
    summary = evaluate(tmp_path / "run", tmp_path / "eval", episodes=3, seed=424242)
    assert summary["trials"] == 30 and summary["goal"] == "choice_reaction"
    assert summary["success_rate"] >= 0.8, summary["headline"]
    assert 0.3 < summary["mean_operate_time_s"] < 2.0
    assert summary["force"]["mean_peak_n"] > 0.5
    trajectories = np.load(tmp_path / "eval" / "trajectories.npz")
    assert trajectories["button_travel"].shape[1] == 4 and trajectories["button_travel"].max() >= 0.5
    # The replay's scene and states move the buttons: their joints are in the recorded qpos.
    scene = mujoco.MjModel.from_binary_path(str(tmp_path / "eval" / "model.mjb"))
    addresses = [scene.joint(f"device/device/button_{i}").qposadr[0] for i in range(4)]
    assert trajectories["qpos"].shape[1] == scene.nq
    assert trajectories["qpos"][:, addresses].max() >= 0.005  # a button pushed in by at least half its travel


def test_simuser_evaluate_runs_a_device_user_on_another_device_placed_as_trained(tmp_path, capsys):
    from sim.cli import main

    row = [(0.18, 0.0), (0.06, 0.0), (-0.06, 0.0), (-0.18, 0.0)]
    first = write(tmp_path, "row.xml", device_models.button_panel(row, radius_m=0.03))
    untrained_device_user(tmp_path, first, 2)
    other = write(tmp_path, "grid.xml", device_models.button_panel())
    out = tmp_path / "eval"
    assert main(["evaluate", str(tmp_path / "run"), "--episodes", "1", "--device", str(other), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    # No pointing variant or target sites: the device task operates the other panel, where it was trained.
    assert summary["task_params"]["device_path"] == "grid.xml" and summary["trials"] == 2
    assert summary["task_params"]["device_position_m"] == list(PANEL_POSITION_M)
    assert "variant" not in summary
