import dataclasses
import math

import mujoco
import numpy as np
import pytest

from sim.body import landmarks
from sim.env import SimUserEnv
from sim.perception import VisionConfig
from sim.tasks.pointing.task import BACKDROP_GREY, BACKDROP_TINT, PointingConfig, PointingTask, iso_order, shaped_reward

DT = 0.05


@pytest.fixture
def env():
    env = SimUserEnv(vision=False)
    env.reset(seed=1)
    yield env
    env.close()


def step(env, fingertip):
    return env.task.step(env.model, env.physics.state, np.asarray(fingertip, dtype=float), DT, env.np_random)


def outside_by(env, distance_m):
    """A fingertip position ``distance_m`` outside the current target's surface."""
    task = env.task
    return task.target_position + np.array([0.0, 0.0, task.target_radius_m + distance_m])


def test_shaped_reward_matches_eq_4_at_hand_computed_distances():
    assert shaped_reward(0.0, 10) == 0.0
    assert shaped_reward(0.1, 10) == pytest.approx((math.exp(-1) - 1) / 10)  # -0.0632
    assert shaped_reward(0.3, 10) == pytest.approx(-0.09502129, abs=1e-8)
    assert shaped_reward(5.0, 10) == pytest.approx(-0.1, abs=1e-6)


def test_reward_outside_inside_and_on_a_hit(env):
    outcome = step(env, outside_by(env, 0.2))
    assert outcome.reward_terms["pointing"] == pytest.approx((math.exp(-2) - 1) / 10)
    assert not outcome.events["inside_target"]
    # 0.5 s dwell at 20 Hz: nine steps inside pay 0, the tenth is the hit and pays 8.
    centre = env.task.target_position.copy()
    for _ in range(9):
        outcome = step(env, centre)
        assert outcome.events["inside_target"] and not outcome.events["hit"]
        assert outcome.reward_terms["pointing"] == 0.0
    outcome = step(env, centre)
    assert outcome.events["hit"] and outcome.events["new_target"]
    assert outcome.reward_terms["pointing"] == 8.0
    assert not np.allclose(env.task.target_position, centre)


def test_leaving_the_target_restarts_the_dwell(env):
    centre = env.task.target_position.copy()
    for _ in range(8):
        step(env, centre)
    step(env, outside_by(env, 0.01))
    for _ in range(9):
        assert not step(env, centre).events["hit"]
    assert step(env, centre).events["hit"]


def test_timeout_after_four_seconds_without_a_hit(env):
    far = outside_by(env, 0.5)
    first_target = env.task.target_position.copy()
    for _ in range(79):
        outcome = step(env, far)
        assert not outcome.events["timeout"]
    outcome = step(env, far)  # 80 steps x 50 ms = 4 s
    assert outcome.events["timeout"] and outcome.events["new_target"] and not outcome.events["hit"]
    assert not np.allclose(env.task.target_position, first_target)


def test_episode_ends_after_14_targets(env):
    finished = 0
    while True:
        for _ in range(10):
            outcome = step(env, env.task.target_position.copy())
        finished += 1
        assert outcome.events["hit"]
        if outcome.terminated:
            break
        assert finished < 14
    assert finished == 14
    assert env.task.stateful_observation()[0] == pytest.approx(-1.0)  # no targets left


def test_targets_lie_in_the_plane_and_keep_their_distance():
    task = PointingTask(PointingConfig(), landmarks())
    env = SimUserEnv(vision=False)
    rng = np.random.default_rng(0)
    shoulder = landmarks().shoulder
    centre = shoulder + np.array([0.55, -0.10, 0.0])
    previous, close = None, 0
    for _ in range(2000):
        task._spawn(env.model, env.physics.state, rng, previous)
        position = task.target_position
        assert position[0] == pytest.approx(centre[0])
        assert abs(position[1] - centre[1]) <= 0.3 and abs(position[2] - centre[2]) <= 0.3
        assert 0.05 <= task.target_radius_m <= 0.15
        if previous is not None and np.linalg.norm(position - previous) < 0.3:
            close += 1
        previous = position.copy()
    # Ten tries fail only rarely (the paper's "in rare cases").
    assert close < 20


def test_targets_out_of_reach_are_drawn_again():
    shoulder = landmarks().shoulder
    env = SimUserEnv(vision=False)
    rng = np.random.default_rng(3)
    volume = {"plane_offset_forward_m": 0.5, "plane_depth_m": 0.3, "target_radius_min_m": 0.01}
    unlimited = PointingTask(PointingConfig(**volume), landmarks())
    limited = PointingTask(PointingConfig(**volume, max_reach_m=0.65), landmarks())
    reaches = {}
    for name, task in (("unlimited", unlimited), ("limited", limited)):
        reaches[name] = []
        for _ in range(1000):
            task._spawn(env.model, env.physics.state, rng, previous=None)
            reaches[name].append(np.linalg.norm(task.target_position - shoulder))
    # About a fifth of that box lies beyond 0.65 m; with the limit, none of it, and the rest of it still covered.
    assert 0.12 < np.mean(np.array(reaches["unlimited"]) > 0.65) < 0.3
    assert max(reaches["limited"]) <= 0.65 + 1e-9 and min(reaches["limited"]) < 0.4
    # A volume wholly out of reach: the last draw is brought in to the limit, along its line to the shoulder.
    far = PointingTask(PointingConfig(plane_offset_forward_m=1.5, max_reach_m=0.65), landmarks())
    far._spawn(env.model, env.physics.state, rng, previous=None)
    assert np.linalg.norm(far.target_position - shoulder) == pytest.approx(0.65)


class CountingRng:
    def __init__(self):
        self.rng = np.random.default_rng(0)
        self.position_draws = 0

    def uniform(self, low, high, size=None):
        self.position_draws += 1
        return self.rng.uniform(low, high, size)

    def integers(self, high):
        return 0


def test_rejection_sampling_gives_up_after_max_tries():
    config = PointingConfig(min_target_distance_m=3.0)  # impossible on the 0.6 m plane
    task = PointingTask(config, landmarks())
    env = SimUserEnv(vision=False)
    rng = CountingRng()
    task._spawn(env.model, env.physics.state, rng, previous=np.zeros(3))
    # Each try draws lateral and vertical coordinates; then one draw for the radius.
    assert rng.position_draws == 2 * config.max_sampling_tries + 1


def test_stateful_information_counts_targets_and_dwell(env):
    np.testing.assert_allclose(env.task.stateful_observation(), [1.0, -1.0])
    centre = env.task.target_position.copy()
    for _ in range(5):
        step(env, centre)
    np.testing.assert_allclose(env.task.stateful_observation(), [1.0, 0.0], atol=1e-6)


def test_iso_variant_visits_13_targets_across_the_circle():
    assert iso_order(13) == [0, 7, 1, 8, 2, 9, 3, 10, 4, 11, 5, 12, 6]
    env = SimUserEnv(task_config=PointingConfig(variant="iso"), vision=False)
    env.reset(seed=0)
    positions = []
    for _ in range(13):
        positions.append(env.task.target_position.copy())
        assert env.task.target_radius_m == 0.05
        for _ in range(10):
            step(env, env.task.target_position.copy())
    positions = np.array(positions)
    centre = landmarks().shoulder + np.array([0.55, -0.10, 0.0])
    np.testing.assert_allclose(np.linalg.norm(positions - centre, axis=1), 0.15, atol=1e-9)
    assert len({tuple(p.round(6)) for p in positions}) == 13
    # Consecutive targets lie nearly opposite each other on the circle.
    jumps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    assert jumps.min() > 0.29


def test_config_rejects_nonsense():
    with pytest.raises(ValueError, match="variant"):
        PointingConfig(variant="grid")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="target_radius"):
        PointingConfig(target_radius_min_m=0.2, target_radius_max_m=0.1)


PANEL_XML = """<mujoco model="panel">
  <worldbody>
    <body name="panel">
      <geom type="box" size="0.01 0.2 0.15"/>
      <site name="target_play" pos="-0.02 0.08 0.05" size="0.04"/>
      <site name="target_stop" pos="-0.02 -0.08 -0.05" size="0.07"/>
      <site name="logo" pos="-0.02 0 0.12" size="0.01"/>
      <body name="dial" pos="-0.02 0 -0.1">
        <joint name="dial" type="hinge" axis="1 0 0"/>
        <geom type="sphere" size="0.02"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture
def panel(tmp_path):
    path = tmp_path / "panel.xml"
    path.write_text(PANEL_XML)
    return path


def device_env(path, **params):
    return SimUserEnv(task_config=PointingConfig(variant="device", device_path=str(path), **params), target=True)


def test_device_sites_named_target_are_the_targets_where_the_placement_puts_them(panel):
    shoulder = landmarks().shoulder
    env = device_env(panel, device_position_m=[0.5, -0.1, 0.05], device_euler_deg=[0, 0, 90])
    env.reset(seed=0)
    targets = {t.name: t for t in env.task.site_targets}
    assert list(targets) == ["target_play", "target_stop"]
    # Rotated 90° about z, a site at local (x, y, z) lies at (-y, x, z) from the device's origin.
    origin = shoulder + np.array([0.5, -0.1, 0.05])
    np.testing.assert_allclose(targets["target_play"].position, origin + np.array([-0.08, -0.02, 0.05]), atol=1e-9)
    np.testing.assert_allclose(targets["target_stop"].position, origin + np.array([0.08, -0.02, -0.05]), atol=1e-9)
    assert (targets["target_play"].radius_m, targets["target_stop"].radius_m) == (0.04, 0.07)
    seen = set()
    for _ in range(6):
        name = env.task.target_name
        seen.add(name)
        np.testing.assert_allclose(env.task.target_position, targets[name].position)
        assert env.task.target_radius_m == targets[name].radius_m
        outcome = step(env, env.task.target_position)  # inside: dwell until the hit brings the next target
        while not outcome.events["new_target"]:
            outcome = step(env, env.task.target_position)
        assert env.task.target_name != name  # two sites: never the same one twice in a row
    assert seen == {"target_play", "target_stop"}
    assert env.model.joint("pointing/device/dial").qposadr[0] == 16  # after the arm's 16 joints
    env.close()


def test_named_target_sites_and_clear_errors_for_missing_ones(panel, tmp_path):
    env = device_env(panel, target_sites=["logo"])
    env.reset(seed=0)
    assert [t.name for t in env.task.site_targets] == ["logo"]
    assert env.task.target_radius_m == 0.01
    env.close()
    with pytest.raises(ValueError, match="no site 'nope'; its sites: target_play, target_stop, logo"):
        device_env(panel, target_sites=["nope"])
    plain = tmp_path / "plain.xml"
    plain.write_text(PANEL_XML.replace('name="target_', 'name="key_'))
    with pytest.raises(ValueError, match="no site named target"):
        device_env(plain)
    with pytest.raises(ValueError, match="set device_path"):
        PointingConfig(variant="device")


def test_a_device_beside_random_targets_changes_neither_the_arm_nor_the_targets(panel):
    # Without the eye, which sees the device (test_the_eye_sees_a_device_and_what_it_hides).
    plain = SimUserEnv(target=True, vision=False)
    beside = SimUserEnv(task_config=PointingConfig(device_path=str(panel)), target=True, vision=False)
    first, _ = plain.reset(seed=4)
    second, _ = beside.reset(seed=4)
    for key in first:
        np.testing.assert_array_equal(first[key], second[key])
    action = np.full(26, 0.3, dtype=np.float32)
    for _ in range(5):
        first = plain.step(action)[0]
        second = beside.step(action)[0]
    np.testing.assert_allclose(first["proprioception"], second["proprioception"], atol=1e-9)
    assert beside.model.nbody > plain.model.nbody
    plain.close()
    beside.close()


def test_the_eye_sees_a_device_and_what_it_hides(panel, tmp_path):
    """A device's visible geoms are in the eye's image: a wall between the eye and the target plane hides the
    target; a geom of a hidden group (3) is not drawn."""
    wall = tmp_path / "wall.xml"
    wall.write_text('<mujoco><worldbody><geom type="box" size="0.005 0.4 0.4" rgba="0.5 0.5 0.5 1"/>'
                    '</worldbody></mujoco>')  # fmt: skip
    hidden = tmp_path / "hidden.xml"
    hidden.write_text(wall.read_text().replace('type="box"', 'type="box" group="3"'))

    def depth_at_target(device):
        params = {"device_path": str(device), "device_position_m": [0.3, -0.1, 0.1]} if device else {}
        env = SimUserEnv(task_config=PointingConfig(**params), vision=True)
        env.reset(seed=0)
        env.physics.state.mocap_pos[env.task._mocap_id] = env.task.focus_point
        env.physics.forward()
        depth = (env._observe()["vision"][0, 40, 60] + 1) / 2 * 2.0
        env.close()
        return depth

    open_view = depth_at_target(None)
    assert depth_at_target(wall) < open_view - 0.15  # the wall, nearer than the target
    assert depth_at_target(hidden) == pytest.approx(open_view)


def test_a_curriculum_can_move_and_shrink_the_target_plane_between_episodes():
    env = SimUserEnv(vision=False)
    env.update_task_config(plane_offset_right_m=-0.05, plane_offset_up_m=-0.15, plane_width_m=0.30, plane_height_m=0.20)
    shoulder = landmarks().shoulder
    heights = []
    for seed in range(20):
        env.reset(seed=seed)
        offset = env.task.target_position - shoulder
        assert offset[0] == pytest.approx(0.55)
        assert 0.05 - 0.15 <= offset[1] <= 0.05 + 0.15 and -0.25 <= offset[2] <= -0.05
        heights.append(offset[2])
    assert max(heights) - min(heights) > 0.1  # spread over the shifted plane, not pinned to its centre
    env.close()


def test_a_share_of_the_targets_may_be_drawn_in_a_focus_box_and_the_rest_as_before():
    shoulder = landmarks().shoulder
    focus = {"focus_centre_m": (0.375, -0.15, -0.27), "focus_size_m": (0.05, 0.20, 0.06)}

    def offsets(**params):
        env = SimUserEnv(task_config=PointingConfig(**params), vision=False)
        found = []
        for seed in range(60):
            env.reset(seed=seed)
            found.append(env.task.target_position - shoulder)
        env.close()
        return np.array(found)

    def in_focus(offset):
        return bool(np.all(np.abs(offset - focus["focus_centre_m"]) <= np.array(focus["focus_size_m"]) / 2 + 1e-9))

    plain = offsets()
    assert not any(in_focus(offset) for offset in plain)  # the paper's plane, 55 cm ahead
    assert all(in_focus(offset) for offset in offsets(focus_share=1.0, **focus))
    half = sum(in_focus(offset) for offset in offsets(focus_share=0.5, **focus))
    assert 18 <= half <= 42  # about half of 60 (binomial, p = 0.5: 18-42 holds with probability > 0.999)
    np.testing.assert_array_equal(offsets(focus_share=0.0, **focus), plain)  # no share: the same draws
    with pytest.raises(ValueError, match="focus_size_m takes three numbers"):
        PointingConfig(focus_size_m=(0.1, 0.1))
    with pytest.raises(ValueError, match="focus_share"):
        PointingConfig(focus_share=1.5)


def test_a_share_of_the_targets_may_stand_on_a_panel_that_the_eye_sees():
    """With backdrop_share a panel stands behind the target, its face 2 mm behind the target's centre and the
    target on it, turned no more than backdrop_tilt_deg; the eye sees it; without the share there is none."""
    env = SimUserEnv(task_config=PointingConfig(backdrop_share=1.0, backdrop_tilt_deg=30.0), vision=VisionConfig())
    geom = env.model.geom("pointing/backdrop").id
    for seed in range(10):
        obs, _ = env.reset(seed=seed)
        task = env.task
        # A geom of the world body: its place and orientation are the model's, which the task sets.
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, env.model.geom_quat[geom])
        centre, rotation = env.model.geom_pos[geom], rotation.reshape(3, 3)
        local = rotation.T @ (task.target_position - centre)  # the target in the panel's frame
        thickness, width, height = env.model.geom_size[geom]
        assert local[0] == pytest.approx(-thickness - 0.002)  # 2 mm in front of the face the user sees
        # The whole target on the face where it fits, else at its middle.
        assert abs(local[1]) <= max(width - task.target_radius_m, 0.0) + 1e-9
        assert abs(local[2]) <= max(height - task.target_radius_m, 0.0) + 1e-9
        assert 0.08 <= width <= 0.20 and 0.08 <= height <= 0.20
        normal_tilt = math.degrees(math.acos(rotation[0, 0]))  # the panel's normal against straight ahead
        assert normal_tilt <= math.degrees(math.acos(math.cos(math.radians(30)) ** 2)) + 1e-6
        # The eye sees far more near surface than the target alone: the panel around it.
        assert np.sum(obs["vision"][0] < 0.9) > 2 * np.sum(np.abs(obs["vision"][0] - obs["vision"][0].min()) < 0.01)
    env.close()
    plain = SimUserEnv(task_config=PointingConfig(), vision=False)
    assert "pointing/backdrop" not in [plain.model.geom(i).name for i in range(plain.model.ngeom)]
    half = SimUserEnv(task_config=PointingConfig(backdrop_share=0.5), vision=False)
    shown = 0
    for seed in range(60):
        half.reset(seed=seed)
        shown += bool(half.model.geom_pos[half.model.geom("pointing/backdrop").id][2] > -50)
    assert 18 <= shown <= 42  # about half of 60 (binomial, p = 0.5: 18-42 holds with probability > 0.999)
    with pytest.raises(ValueError, match="backdrop_share"):
        PointingConfig(backdrop_share=2.0)


def test_with_backdrop_random_grey_each_panel_has_a_grey_of_its_own_from_dark_to_light():
    """Without the option every panel is the light grey; with it the panels range from a dark screen's grey to a
    light plate's, each channel near the panel's level, and the target stays green."""
    greys = []
    for random_grey in (False, True):
        env = SimUserEnv(task_config=PointingConfig(backdrop_share=1.0, backdrop_random_grey=random_grey), vision=False)
        geom, target = env.model.geom("pointing/backdrop").id, env.model.geom("pointing/target").id
        colours = []
        for seed in range(40):
            env.reset(seed=seed)
            colours.append(env.model.geom_rgba[geom].copy())
            assert env.model.geom_rgba[target] == pytest.approx([0.1, 0.8, 0.1, 1.0])
        greys.append(np.array(colours))
        env.close()
    assert greys[0] == pytest.approx(np.tile(BACKDROP_GREY, (40, 1)))
    levels = greys[1][:, :3].mean(axis=1)
    assert levels.min() < 0.3 and levels.max() > 0.7  # dark and light panels among 40 (uniform 0.05-0.95)
    assert np.all(greys[1][:, :3] >= 0.0) and np.all(greys[1][:, :3] <= 1.0)
    assert np.ptp(greys[1][:, :3], axis=1).max() <= 2 * BACKDROP_TINT + 1e-9  # grey, never green
    assert np.all(greys[1][:, 3] == 1.0)


def test_a_curriculum_can_give_the_targets_depth():
    env = SimUserEnv(vision=False)
    env.update_task_config(plane_offset_forward_m=0.45, plane_depth_m=0.20)
    shoulder = landmarks().shoulder
    forward = []
    for seed in range(30):
        env.reset(seed=seed)
        forward.append((env.task.target_position - shoulder)[0])
    assert 0.35 <= min(forward) < 0.40 and 0.50 < max(forward) <= 0.55
    with pytest.raises(ValueError, match="plane_depth_m"):
        PointingConfig(plane_depth_m=-0.1)
    env.close()


def test_log_uniform_radii_put_as_many_targets_under_the_geometric_mean_as_over_it():
    from sim.tasks.pointing.task import _sample_radius

    rng = np.random.default_rng(0)
    config = PointingConfig(
        target_radius_min_m=0.01, target_radius_max_m=0.15, target_radius_distribution="log_uniform"
    )
    radii = np.array([_sample_radius(config, rng) for _ in range(4000)])
    assert radii.min() >= 0.01 and radii.max() <= 0.15
    assert abs(np.median(radii) - math.sqrt(0.01 * 0.15)) < 0.003
    assert abs(np.mean(radii < 0.02) - math.log(2) / math.log(15)) < 0.03  # a quarter of them under 2 cm
    uniform = np.array(
        [_sample_radius(dataclasses.replace(config, target_radius_distribution="uniform"), rng) for _ in range(4000)]
    )
    assert np.mean(uniform < 0.02) < 0.1


def test_the_precision_term_guides_the_last_centimetres_and_is_off_by_default():
    env = SimUserEnv(task_config=PointingConfig(precision_weight=0.5, precision_scale_m=0.02), target=True)
    paper = SimUserEnv(task_config=PointingConfig(), target=True)
    for e in (env, paper):
        e.reset(seed=3)
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
    _, _, _, _, paper_info = paper.step(np.zeros(paper.action_space.shape))
    assert info["reward_pointing"] - paper_info["reward_pointing"] == pytest.approx(
        0.5 * (math.exp(-info["distance_to_target_m"] / 0.02) - 1), rel=1e-6
    )
    assert info["distance_to_target_m"] == paper_info["distance_to_target_m"] > 0
    assert info["reward_pointing"] < paper_info["reward_pointing"] < 0


def test_the_centre_based_precision_term_and_the_dwell_reward_pay_inside_the_target():
    base = PointingConfig(dwell_time_s=1.0, target_radius_min_m=0.05, target_radius_max_m=0.05)
    config = dataclasses.replace(
        base, precision_weight=0.5, precision_scale_m=0.02, precision_from="centre", dwell_reward_per_s=2.0
    )
    env, paper = (SimUserEnv(task_config=c, target=True) for c in (config, base))
    for e in (env, paper):
        e.reset(seed=3)
        e.unwrapped.task.target_position = e.unwrapped.physics.state.site_xpos[e.unwrapped._fingertip].copy()
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
    _, _, _, _, paper_info = paper.step(np.zeros(paper.action_space.shape))
    assert info["inside_target"] and paper_info["inside_target"]
    assert paper_info["reward_pointing"] == 0.0
    # Inside: the dwell pays, and the term still measures the distance from the centre.
    fingertip = env.unwrapped.physics.state.site_xpos[env.unwrapped._fingertip]
    centre = np.linalg.norm(fingertip - env.unwrapped.task.target_position)
    expected = 2.0 * env.unwrapped.control_period_s + 0.5 * (math.exp(-centre / 0.02) - 1)
    assert info["reward_pointing"] == pytest.approx(expected, rel=1e-6)
    assert 0 < centre < 0.05


def test_an_unknown_precision_reference_is_refused():
    with pytest.raises(ValueError, match="precision_from"):
        PointingConfig(precision_from="middle")  # type: ignore[arg-type]
