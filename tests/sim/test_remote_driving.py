import csv
import dataclasses
import json
import math

import gymnasium
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim  # noqa: F401  (registers the environments)
from sim.assets import gamepad
from sim.body import landmarks
from sim.config import PerceptionSettings
from sim.env import SimUserEnv
from sim.evaluation import evaluate
from sim.tasks import task_entry
from sim.tasks.remote_driving.task import RemoteDrivingConfig, car_acceleration, car_start, distance_reward
from tests.sim.helpers import random_rollout, shipped_observations, tiny_trained_run

DT = 0.05


def resting_fingertip():
    env = SimUserEnv(task="remote_driving", vision=False, initial_qpos_noise_rad=0, initial_activation_max=0)
    env.reset(seed=0)
    return env.data.site_xpos[env._fingertip] - landmarks().shoulder


def stick_in_front_of_the_resting_finger(overlap_m=0.004):
    """A config whose knob overlaps the resting fingertip from the front by ``overlap_m``."""
    forward = gamepad.KNOB_RADIUS_M + 0.008 - overlap_m
    tip = resting_fingertip()
    return RemoteDrivingConfig(stick_offset_forward_m=tip[0] + forward, stick_offset_right_m=-tip[1],
                               stick_offset_up_m=tip[2] - gamepad.knob_height_m())  # fmt: skip


def still_env(config=None):
    env = SimUserEnv(task="remote_driving", task_config=config, vision=False, target=True,
                     initial_qpos_noise_rad=0, initial_activation_max=0)  # fmt: skip
    env.reset(seed=0)
    return env


def test_make_gives_the_red_channel_with_history_and_touch():
    env = gymnasium.make("sim/RemoteDriving-v0")
    assert set(env.observation_space.spaces) == {"proprioception", "vision", "tactile"}
    assert env.observation_space["vision"].shape == (2, 80, 120)
    assert env.unwrapped.task.needs_contacts
    assert not env.unwrapped.model.opt.disableflags & 1  # contacts stay on
    env.close()
    # Knob position and radius, then the car's offset from the box and its velocity.
    assert gymnasium.make("sim/RemoteDriving-v0", vision=False, target=True).observation_space["target"].shape == (6,)


@pytest.mark.parametrize("vision", [True, False])
def test_passes_the_gymnasium_env_checker(vision):
    check_env(SimUserEnv(task="remote_driving", vision=vision, target=not vision), skip_render_check=True)


def test_same_seed_same_episode():
    def rollout(seed):
        env = SimUserEnv(task="remote_driving", vision=False, target=True)
        first, *rest = random_rollout(env, seed, 15)
        return [first["target"], *(np.r_[obs["target"], obs["proprioception"]] for obs in rest)]

    first, second = rollout(4), rollout(4)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(first[0], rollout(5)[0])


def test_car_and_box_start_on_the_track():
    env = still_env()
    task = env.task
    for seed in range(20):
        env.reset(seed=seed)
        assert abs(task.car_position_m) <= 0.5 - 0.035
        assert abs(task.box_position_m) <= 0.5 - 0.15
        np.testing.assert_allclose(env.data.qpos[task._ids["car_qpos"]], task.car_position_m)
        env.physics.forward()
        box = env.data.mocap_pos[task._ids["box_mocap"]]
        np.testing.assert_allclose(box, task.track_point(task.box_position_m))


def test_car_starts_at_least_the_minimum_distance_from_the_box_uniformly():
    rng = np.random.default_rng(0)
    box_travel, travel = 0.35, 0.5 - 0.035
    started_inside = {}
    for gap in (0.0, 0.2):
        config = RemoteDrivingConfig(car_min_start_distance_m=gap)
        starts = [(box, car_start(box, config, rng)) for box in rng.uniform(-box_travel, box_travel, 4000)]
        offsets = np.array([car - box for box, car in starts])
        assert all(abs(car) <= travel for _, car in starts)
        assert np.abs(offsets).min() >= gap
        # With the box in the middle the car is as likely left of it as right of it.
        middle = np.array([car for box, car in starts if abs(box) < 0.05])
        assert abs(np.mean(middle > 0) - 0.5) < 0.1
        started_inside[gap] = np.mean(np.abs(offsets) <= 0.15)
    # The paper's starts (gap 0) put the car inside the 0.3 m box about a third of the time.
    assert 0.25 < started_inside[0.0] < 0.4 and started_inside[0.2] == 0
    env = still_env(RemoteDrivingConfig(car_min_start_distance_m=0.2))
    for seed in range(10):
        env.reset(seed=seed)
        assert abs(env.task.car_position_m - env.task.box_position_m) >= 0.2
    with pytest.raises(ValueError, match="car_min_start_distance_m"):
        RemoteDrivingConfig(car_min_start_distance_m=0.5)


def test_car_starts_on_the_asked_side_of_the_box_as_often_as_asked():
    rng = np.random.default_rng(1)
    config = RemoteDrivingConfig(car_min_start_distance_m=0.2, car_start_left_probability=0.8)
    boxes = rng.uniform(-0.1, 0.1, 2000)  # room on both sides
    left = np.mean([car_start(box, config, rng) < box - 0.2 + 1e-9 for box in boxes])
    assert 0.76 < left < 0.84
    # With no room on the asked side the car starts on the other.
    always_left = dataclasses.replace(config, car_start_left_probability=1.0)
    assert all(car_start(-0.35, always_left, rng) >= -0.15 for _ in range(50))
    assert all(car_start(0.0, always_left, rng) <= -0.2 for _ in range(50))
    with pytest.raises(ValueError, match="car_start_left_probability"):
        RemoteDrivingConfig(car_start_left_probability=1.5)


def test_car_approach_pays_for_each_metre_closer_and_takes_for_each_metre_away():
    env = still_env(RemoteDrivingConfig(car_approach_reward_per_m=10.0))
    task, state = env.task, env.physics.state
    knob = task.target_position.copy()
    task.box_position_m = 0.0
    paid = []
    for car in (0.4, 0.35, 0.38, 0.38):
        state.qpos[task._ids["car_qpos"]] = car
        env.physics.forward()
        paid.append(task.step(env.model, state, knob, DT, env.np_random).reward_terms["car_approach"])
    # 5 cm closer, 3 cm away, still.
    assert paid[1:] == [pytest.approx(0.5), pytest.approx(-0.3), pytest.approx(0.0)]
    # The paper's reward has no such term.
    _, _, _, _, info = still_env().step(np.zeros(26, dtype=np.float32))
    assert info["reward_car_approach"] == 0.0


def test_push_side_moves_the_fingertips_goal_to_the_side_that_drives_the_car_towards_the_box():
    env = still_env(RemoteDrivingConfig(push_side_offset_m=0.015))
    task, state = env.task, env.physics.state
    knob = task.target_position.copy()
    step = np.array([0.015, 0.0, 0.0])
    behind, in_front = knob - step, knob + step

    def fingertip_term(car_m, fingertip):
        task.box_position_m = 0.0
        state.qpos[task._ids["car_qpos"]] = car_m
        env.physics.forward()
        return task.step(env.model, state, fingertip, DT, env.np_random).reward_terms["fingertip_stick"]

    # Car left of the box: it has to go right, a forward push, from behind the knob.
    assert fingertip_term(-0.3, behind) == pytest.approx(0.0)
    assert fingertip_term(-0.3, in_front) == pytest.approx(distance_reward(0.03, 3.0))
    # Car right of the box: from in front.
    assert fingertip_term(0.3, in_front) == pytest.approx(0.0)
    # Car in the box: the knob's centre, as in the paper.
    assert fingertip_term(0.05, knob) == pytest.approx(0.0)
    assert fingertip_term(0.05, behind) == pytest.approx(distance_reward(0.015, 3.0))


def test_car_follows_the_stick_by_second_order_dynamics():
    config = RemoteDrivingConfig()
    env = still_env(config)
    task, state = env.task, env.physics.state
    state.qpos[task._ids["car_qpos"]] = x0 = -0.3
    tilt = 0.7 * config.stick_max_tilt_rad
    a = car_acceleration(tilt, config)
    assert a == pytest.approx(0.7 * config.max_acceleration_m_per_s2)
    c = config.drag_per_s
    for n in range(1, 13):
        # Hold the stick at a fixed tilt; the task reads it and commands the car for the next step.
        state.qpos[task._ids["stick_qpos"]] = tilt
        state.qvel[task._ids["stick_dof"]] = 0.0
        task.step(env.model, state, np.zeros(3), DT, env.np_random)
        assert state.ctrl[task._ids["car_motor"]] == pytest.approx(a)
        env.physics.step(env.substeps)
        t = n * DT
        velocity = a / c * (1 - math.exp(-c * t))
        position = x0 + a / c * t - a / c**2 * (1 - math.exp(-c * t))
        assert state.qvel[task._ids["car_dof"]] == pytest.approx(velocity, rel=2e-3)
        # Semi-implicit Euler at 2 ms runs ahead of the exact solution by about h·v/2.
        assert state.qpos[task._ids["car_qpos"]] == pytest.approx(position, abs=1e-3)
    # Positive (forward) tilt drives the car to the user's right.
    assert env.data.body("remote_driving/track/car").xpos[1] < task.track_point(x0)[1]
    assert car_acceleration(-1.0, config) == -config.max_acceleration_m_per_s2  # clipped at full tilt


@pytest.mark.parametrize("cap", gamepad.CAPS)
def test_the_stick_tilts_as_far_as_configured_in_radians(cap):
    # MjSpec, as MJCF, reads angles in degrees unless told otherwise: the range once compiled to ±0.35°.
    env = still_env(RemoteDrivingConfig(stick_cap=cap, stick_max_tilt_rad=0.3))
    np.testing.assert_allclose(env.model.joint("remote_driving/gamepad/tilt").range, [-0.3, 0.3])
    assert env.task.target_position[2] - env.task._pivot[2] == pytest.approx(gamepad.knob_height_m(cap))


def stick_tilt_after_sliding(cap, forward_m, settle_s=0.6):
    """The stick's tilt after a fingertip-sized sphere, resting on the top of the knob with a light touch (its
    weight, 0.2 N), is driven ``forward_m`` forward (a stiff position servo along x; free to ride up and down)."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    pad = gamepad.get_spec(0.35, 0.05, 5e-4, 2e-5, cap)
    spec.attach(pad, prefix="pad/", frame=spec.worldbody.add_frame())
    top = gamepad.knob_height_m(cap) + (gamepad.KNOB_RADIUS_M if cap == "ball" else 0.0)
    finger = spec.worldbody.add_body(name="finger", pos=[0, 0, top + 0.008])
    finger.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.008, 0, 0], mass=0.02)
    finger.add_joint(name="x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    finger.add_joint(name="z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
    spec.add_actuator(target="x", trntype=mujoco.mjtTrn.mjTRN_JOINT, gainprm=[200] + [0] * 9,
                      biastype=mujoco.mjtBias.mjBIAS_AFFINE, biasprm=[0, -200, -5] + [0] * 7)  # fmt: skip
    model = spec.compile()
    data = mujoco.MjData(model)
    steps = round(settle_s / model.opt.timestep)
    for i in range(steps):
        data.ctrl[0] = forward_m * min(1.0, 2 * i / steps)  # glide there over the first half
        mujoco.mj_step(model, data)
    return float(data.qpos[model.joint("pad/tilt").qposadr[0]])


def test_a_fingertip_resting_in_the_cup_tilts_the_stick_either_way_by_sliding_and_on_the_ball_hardly():
    max_tilt = 0.35
    assert stick_tilt_after_sliding("cup", 0.0) == pytest.approx(0.0, abs=1e-3)
    forward, back = stick_tilt_after_sliding("cup", 0.012), stick_tilt_after_sliding("cup", -0.012)
    # Measured: ±0.15 rad, 43 % of the stick's travel, for a slide of 1.2 cm either way.
    assert forward > 0.3 * max_tilt and back < -0.3 * max_tilt
    # On the ball only friction drags the knob, and the fingertip slides off the top: 0.03 rad (measured).
    assert abs(stick_tilt_after_sliding("ball", 0.012)) < forward / 2


def test_pushing_the_knob_tilts_the_stick_and_pays_the_touch_bonus_once():
    env = still_env(stick_in_front_of_the_resting_finger())
    infos, tilts, touch = [], [], []
    for _ in range(12):
        obs, _, _, _, info = env.step(np.zeros(26, dtype=np.float32))
        infos.append(info)
        tilts.append(env.task.stick_tilt_rad)
        touch.append(obs["tactile"][0])
    # The resting fingertip overlaps the knob: the first step knocks the stick forward, far past a degree
    # (measured: 0.17 rad), and it springs back.
    assert tilts[0] > 0.1 and min(tilts) < tilts[0] / 2
    first = [i for i, info in enumerate(infos) if info["first_touch"]]
    assert len(first) == 1 and infos[first[0]]["touching_stick"] and touch[first[0]] > 0
    assert [info["reward_stick_bonus"] for info in infos] == [0.8 if i == first[0] else 0.0 for i in range(12)]
    assert all(info["reward_stick_touch"] == 0.0 for info in infos)  # the paper's reward pays no touch time
    env.reset(seed=1)
    assert not env.task.touched_stick


def test_touching_the_knob_pays_for_each_second_it_lasts_when_asked():
    env = still_env(dataclasses.replace(stick_in_front_of_the_resting_finger(), touch_reward_per_s=2.0))
    infos = [env.step(np.zeros(26, dtype=np.float32))[4] for _ in range(5)]
    touching = [info["touching_stick"] for info in infos]
    assert any(touching)
    paid = [info["reward_stick_touch"] for info in infos]
    assert paid == [pytest.approx(2.0 * env.control_period_s) if t else 0.0 for t in touching]


def test_reward_terms_at_hand_computed_states():
    assert distance_reward(0.0, 3) == 0.0
    assert distance_reward(0.5, 3) == pytest.approx(math.exp(-1.5) - 1)
    env = still_env()
    task, state = env.task, env.physics.state
    knob = task.target_position.copy()
    # Car 0.1 m from the box centre at rest: inside and parked.
    task.box_position_m = 0.2
    state.qpos[task._ids["car_qpos"]] = 0.3
    env.physics.forward()
    outcome = task.step(env.model, state, knob + np.array([0.0, 0.0, 0.2]), DT, env.np_random)
    terms = outcome.reward_terms
    assert terms["fingertip_stick"] == pytest.approx(math.exp(-0.6) - 1)
    assert terms["car_target"] == pytest.approx((math.exp(-0.3) - 1) / 10)
    assert terms["stick_bonus"] == 0.0 and terms["parked_bonus"] == 8.0 and outcome.events["parked"]
    # Inside the box but too fast: no parking bonus.
    state.qvel[task._ids["car_dof"]] = 0.2
    outcome = task.step(env.model, state, knob, DT, env.np_random)
    assert outcome.reward_terms["parked_bonus"] == 0.0
    # At rest but outside the box.
    state.qvel[task._ids["car_dof"]] = 0.0
    state.qpos[task._ids["car_qpos"]] = 0.4
    outcome = task.step(env.model, state, knob, DT, env.np_random)
    assert outcome.reward_terms["parked_bonus"] == 0.0 and not outcome.events["parked"]
    np.testing.assert_allclose(task.target_details(), [0.2, 0.0])


def test_episodes_last_10_s_and_report_parking_at_the_end():
    env = still_env()
    for n in range(200):
        _, _, terminated, truncated, info = env.step(np.zeros(26, dtype=np.float32))
        assert not terminated and truncated == (n == 199)
    assert info["hit"] == info["parked"] and info["timeout"] == (not info["parked"])


def test_config_rejects_nonsense():
    with pytest.raises(ValueError, match="target_length_m"):
        RemoteDrivingConfig(target_length_m=2.0)
    with pytest.raises(ValueError, match="tilt"):
        RemoteDrivingConfig(stick_max_tilt_rad=2.0)
    with pytest.raises(ValueError, match="unknown stick_cap 'dish'; valid: 'ball', 'cup'"):
        RemoteDrivingConfig(stick_cap="dish")


@pytest.fixture(scope="module")
def briefly_trained(tmp_path_factory):
    perception = PerceptionSettings(target=True, target_relative_to="fingertip", tactile=True)
    return tiny_trained_run(tmp_path_factory, "remote_driving", {"episode_s": 1.0}, perception)


@pytest.mark.slow
def test_evaluation_writes_every_documented_file(briefly_trained, tmp_path):
    summary = evaluate(briefly_trained, tmp_path, episodes=2, rate_hz=20, seed=5)
    for name in ("trials.csv", "trajectories.npz", "model.mjb", "summary.json", "report.html", "report.pdf",
                 "plots/remote_driving_distances.svg", "plots/remote_driving_distances.png"):  # fmt: skip
        assert (tmp_path / name).is_file(), name
    with open(tmp_path / "trials.csv") as file:
        rows = list(csv.DictReader(file))
    schema = task_entry("remote_driving").results
    assert tuple(rows[0]) == schema.trial_columns and [row["episode"] for row in rows] == ["0", "1"]
    for row in rows:
        assert row["parked_at_end"] in ("0", "1") and 0 <= float(row["parked_fraction"]) <= 1
        inside = abs(float(row["car_start_m"]) - float(row["box_m"])) <= 0.15  # the default box is 0.3 m long
        assert row["started_in_box"] == str(int(inside))
    trajectories = np.load(tmp_path / "trajectories.npz")
    steps = len(trajectories["time_s"])
    assert steps == 2 * 101  # the reset, then every 10 ms of 20 steps of 50 ms, per episode
    for key, width in [("qpos", 18), ("fingertip_m", 3), ("activation", 26), ("target_m", 3), ("knob_m", 3)]:
        assert trajectories[key].shape == (steps, width), key
    for key in {*schema.own_trajectories} - {"knob_m"}:
        assert trajectories[key].shape == (steps,), key
    # The car's joint is part of qpos, so a replay from qpos alone shows it moving.
    model = mujoco.MjModel.from_binary_path(str(tmp_path / "model.mjb"))
    car = model.joint("remote_driving/track/drive").qposadr[0]
    np.testing.assert_allclose(trajectories["qpos"][:, car], trajectories["car_position_m"], atol=1e-6)
    offset = trajectories["car_position_m"] - trajectories["box_position_m"]
    np.testing.assert_allclose(trajectories["car_box_distance_m"], np.abs(offset), atol=1e-6)
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["task"] == "remote_driving" and saved["trials"] == 2
    assert saved["success_rate"] == np.mean([int(row["parked_at_end"]) for row in rows])
    outside = [int(row["parked_at_end"]) for row in rows if row["started_in_box"] == "0"]
    assert saved["episodes_started_outside"] == len(outside)
    assert saved["parked_at_end_rate_started_outside"] == (np.mean(outside) if outside else None)
    rights = [row for row in rows if row["started_in_box"] == "0" and float(row["car_start_m"]) < float(row["box_m"])]
    by_direction = saved["started_outside_by_direction"]
    assert by_direction["right"]["episodes"] == len(rights)
    assert by_direction["right"]["episodes"] + by_direction["left"]["episodes"] == len(outside)
    right_parked = [int(row["parked_at_end"]) for row in rights]
    assert by_direction["right"]["parked_at_end_rate"] == (np.mean(right_parked) if rights else None)
    assert summary["headline"] == saved["headline"]


@pytest.mark.parametrize(("name", "entries"), [
    ("remote_driving", {"proprioception", "vision", "tactile"}),
    ("remote_driving_target", {"proprioception", "target", "tactile"}),
])  # fmt: skip
def test_shipped_configs_give_the_documented_observations(name, entries):
    assert shipped_observations(name) == ("remote_driving", entries)
