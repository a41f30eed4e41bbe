import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gymnasium_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import sim  # noqa: F401  (registers the environments)
from sim.body import MUSCLES, joint_name
from sim.config import RunConfig, StartPostureSettings, TrainingSettings
from sim.control import ControlConfig
from sim.env import SimUserEnv
from sim.perception import FoveaConfig, VisionConfig
from sim.scene import BODY_PREFIX, EyeConfig
from sim.tasks.pointing.task import PointingConfig
from sim.training import make_env


def rollout(env, seed, steps=60):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(123)
    trajectory = [obs]
    for _ in range(steps):
        obs, *_ = env.step(rng.uniform(-1, 1, 26).astype(np.float32))
        trajectory.append(obs)
    return trajectory


def test_make_gives_the_papers_observation_and_action_layout():
    env = gymnasium.make("sim/Pointing-v0")
    assert set(env.observation_space.spaces) == {"proprioception", "vision", "stateful"}
    assert env.observation_space["vision"].shape == (1, 80, 120)
    assert env.observation_space["proprioception"].shape == (44,)
    assert env.observation_space["stateful"].shape == (2,)
    assert env.action_space.shape == (26,)
    assert env.action_space.low.min() == -1 and env.action_space.high.max() == 1
    unwrapped = env.unwrapped
    assert unwrapped.model.opt.timestep == 0.002 and unwrapped.substeps == 25
    assert unwrapped.data.qpos.shape == (unwrapped.model.nq,)
    env.close()
    blind = gymnasium.make("sim/Pointing-v0", vision=False)
    assert set(blind.observation_space.spaces) == {"proprioception", "stateful"}
    assert gymnasium.make("sim/Pointing-v0", vision=False, action_rate_hz=100).unwrapped.substeps == 5


def test_sampling_the_physics_inside_a_step_leaves_the_dynamics_unchanged():
    plain, sampled = SimUserEnv(vision=False), SimUserEnv(vision=False)
    samples = []
    sampled.sample_physics(lambda elapsed_s: samples.append((elapsed_s, sampled.data.qpos.copy())), 0.01)
    for env in (plain, sampled):
        env.reset(seed=4)
    rng = np.random.default_rng(5)
    for _ in range(3):
        action = rng.uniform(-1, 1, 26).astype(np.float32)
        assert plain.step(action)[1] == sampled.step(action)[1]
        np.testing.assert_array_equal(plain.data.qpos, sampled.data.qpos)
    # 20 Hz: 25 physics steps of 2 ms a control step, sampled after 5, 10, 15 and 20 of them.
    assert [elapsed for elapsed, _ in samples] == pytest.approx([0.01, 0.02, 0.03, 0.04] * 3)
    assert not np.array_equal(samples[0][1], samples[1][1])
    fast = SimUserEnv(vision=False, action_rate_hz=100)
    fast.sample_physics(lambda elapsed_s: pytest.fail("a 100 Hz step needs no sample inside it"), 0.01)
    fast.reset(seed=4)
    fast.step(np.zeros(26, dtype=np.float32))


@pytest.mark.parametrize("vision", [True, False])
def test_passes_gymnasium_and_sb3_env_checkers(vision):
    env = SimUserEnv(vision=vision)
    gymnasium_check_env(env, skip_render_check=True)
    sb3_check_env(SimUserEnv(vision=vision), warn=False)


def test_same_seed_same_trajectory_other_seed_other_trajectory():
    first, second = rollout(SimUserEnv(), seed=5), rollout(SimUserEnv(), seed=5)
    for a, b in zip(first, second, strict=True):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
    other = rollout(SimUserEnv(), seed=6)
    assert not np.array_equal(first[-1]["proprioception"], other[-1]["proprioception"])


def test_reward_is_the_task_terms_minus_the_effort_cost():
    env = SimUserEnv(vision=False, control=ControlConfig(effort_weight=0.01))
    env.reset(seed=0)
    action = np.full(26, 0.5, dtype=np.float32)
    excitation = np.clip(env.data.act[env._act] + 0.5, 0, 1)
    _, reward, _, _, info = env.step(action)
    assert info["effort"] == pytest.approx(float(excitation @ excitation))
    assert info["effort_cost"] == pytest.approx(0.01 * info["effort"])
    assert reward == pytest.approx(info["reward_pointing"] - info["effort_cost"])
    for event in ("hit", "inside_target", "new_target", "timeout"):
        assert event in info
    np.testing.assert_allclose(env.data.ctrl, excitation)


def test_excitation_change_costs_the_squared_change_since_the_previous_step():
    env = SimUserEnv(vision=False, control=ControlConfig(effort_weight=0.0, excitation_change_weight=0.1))
    env.reset(seed=0)
    start = env.data.act[env._act].copy()
    action = np.zeros(26, dtype=np.float32)
    action[:4] = 0.5
    _, reward, _, _, first = env.step(action)
    excitation = np.clip(start + action, 0, 1)
    assert first["excitation_change_cost"] == pytest.approx(0.1 * float((excitation - start) @ (excitation - start)))
    assert first["excitation_change_cost"] > 0
    assert reward == pytest.approx(first["reward_pointing"] - first["excitation_change_cost"])
    # Holding the same excitation costs nothing; relative control holds it with the action that keeps the
    # activation where the excitation drives it, so repeat the excitation through absolute control instead.
    absolute = ControlConfig(mode="absolute", effort_weight=0.0, excitation_change_weight=0.1)
    held = SimUserEnv(vision=False, control=absolute)
    held.reset(seed=0)
    steady = np.full(26, 0.2, dtype=np.float32)
    held.step(steady)
    _, _, _, _, second = held.step(steady)
    assert second["excitation_change_cost"] == 0.0
    _, _, _, _, third = held.step(-steady)
    assert third["excitation_change_cost"] == pytest.approx(0.1 * 26 * 0.2**2, rel=1e-5)


def test_zero_effort_option_costs_nothing():
    env = SimUserEnv(vision=False, control=ControlConfig(effort_weight=0.0))
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.ones(26, dtype=np.float32))
    assert info["effort"] > 0 and info["effort_cost"] == 0.0
    assert reward == info["reward_pointing"]


def test_muscles_move_the_arm():
    env = SimUserEnv(vision=False)
    env.reset(seed=0)
    start = env.data.site_xpos[env._fingertip].copy()
    flexors = [MUSCLES.index(name) for name in ("BIClong", "BICshort", "BRA", "BRD")]
    action = np.full(26, -1.0, dtype=np.float32)
    action[flexors] = 1.0
    for _ in range(20):
        env.step(action)
    # Elbow flexors alone lift the hand towards the shoulder.
    assert env.data.site_xpos[env._fingertip][2] - start[2] > 0.15


def test_proprioception_is_normalised_where_bounded():
    env = SimUserEnv(vision=False)
    obs = rollout(env, seed=0, steps=40)
    for o in obs:
        p = o["proprioception"]
        assert np.all(np.abs(p[:5]) <= 1) and np.all(np.abs(p[15:41]) <= 1)


def test_eye_sees_the_target_and_its_depth():
    env = SimUserEnv(vision=VisionConfig(channels=("r", "g", "b", "depth")))
    env.reset(seed=0)
    task, state = env.task, env.physics.state
    # Put the target where the eye looks (image centre) and refresh the scene.
    state.mocap_pos[task._mocap_id] = task.focus_point
    env.physics.forward()
    image = env._observe()["vision"]
    eye = env.data.cam("eye").xpos
    distance, radius = np.linalg.norm(task.focus_point - eye), task.target_radius_m
    depth_m = (image[3, 40, 60] + 1) / 2 * 2.0
    # The eye draws spheres with 4 stacks, so the surface it sees is at most r(1 - cos 45°) inside.
    assert distance - radius - 0.003 <= depth_m <= distance - radius * np.cos(np.pi / 4)
    green, red = image[1, 40, 60], image[0, 40, 60]
    assert green > red + 0.5  # the target is green
    # Moving the target away changes the image; the centre now sees the far background.
    state.mocap_pos[task._mocap_id] = task.focus_point + np.array([0.0, 0.3, 0.3])
    env.physics.forward()
    moved = env._observe()["vision"]
    assert moved[3, 40, 60] == pytest.approx(1.0)
    assert np.abs(moved - image).max() > 1.0


def test_the_eye_sees_a_target_where_the_task_has_just_put_it():
    """After a hit the task puts the next target in place once the step's physics is done; the frame of that
    same step shows it there (the physics placed the bodies before it integrated, and not the moved target)."""
    env = SimUserEnv(vision=VisionConfig())
    env.reset(seed=0)
    task, state = env.task, env.physics.state
    state.mocap_pos[task._mocap_id] = task.focus_point + np.array([0.0, 0.3, 0.3])
    env.physics.forward()
    assert env._observe()["vision"][0, 40, 60] == pytest.approx(1.0)  # the far background at the centre
    env.step(np.zeros(26, dtype=np.float32))
    state.mocap_pos[task._mocap_id] = task.focus_point  # as the task does it: no forward after it
    depth_m = (env._observe()["vision"][0, 40, 60] + 1) / 2 * 2.0
    distance = np.linalg.norm(task.focus_point - env.data.cam("eye").xpos)
    assert distance - task.target_radius_m - 0.003 <= depth_m <= distance


def test_a_narrower_eye_with_more_pixels_sees_a_small_target_larger():
    """The same 1 cm target at the centre of view covers many more pixels of a 240 x 160 eye at 40° than of the
    paper's 120 x 80 at 80° (about four times finer each way: twice the pixels, half the angle)."""

    def target_pixels(vision: VisionConfig) -> int:
        env = SimUserEnv(task_config=PointingConfig(target_radius_min_m=0.01, target_radius_max_m=0.01), vision=vision)
        env.reset(seed=0)
        env.physics.state.mocap_pos[env.task._mocap_id] = env.task.focus_point
        env.physics.forward()
        image = env._observe()["vision"]
        assert image.shape == (1, vision.height_px, vision.width_px)
        assert env.model.cam_fovy[env.model.camera("eye").id] == vision.fovy_deg
        # The target is nearer than anything behind it at the image centre: count the pixels as near as it.
        centre = image[0, vision.height_px // 2, vision.width_px // 2]
        env.close()
        return int(np.sum(np.abs(image[0] - centre) < 0.01))

    paper = target_pixels(VisionConfig())
    fine = target_pixels(VisionConfig(width_px=240, height_px=160, fovy_deg=40.0))
    assert 1 <= paper <= 6
    assert fine >= 6 * paper  # 16 times the area in theory; edge pixels and the few-sided sphere take some
    with pytest.raises(ValueError, match="fields of view differ"):
        SimUserEnv(vision=VisionConfig(fovy_deg=40.0), eye=EyeConfig())


def test_the_fovea_follows_the_fingertip_and_sees_a_small_target_beside_it():
    """The foveal view looks at the fingertip wherever the arm is: the fingertip is at its centre at rest and
    after the arm has moved, and a 1 cm target 2 cm beside the fingertip is a blob of pixels there that the
    paper's eye draws as a pixel or two."""
    env = SimUserEnv(task_config=PointingConfig(target_radius_min_m=0.01, target_radius_max_m=0.01),
                     vision=VisionConfig(), fovea=FoveaConfig())  # fmt: skip
    assert env.observation_space["fovea"].shape == (1, 64, 64)
    assert env.model.cam_fovy[env.model.camera("fovea").id] == 12.0
    obs, _ = env.reset(seed=0)

    def fingertip_depth_m() -> float:
        return float(np.linalg.norm(env.data.site_xpos[env._fingertip] - env.data.cam("fovea").xpos))

    def centre_depth_m(image: np.ndarray) -> float:
        return float((image[0, 31:33, 31:33].min() + 1) / 2 * 2.0)

    # The nearest surface at the centre is the fingertip's pad, within its radius of the fingertip site.
    assert abs(centre_depth_m(obs["fovea"]) - fingertip_depth_m()) < 0.02
    for _ in range(10):
        obs, *_ = env.step(np.ones(26, dtype=np.float32))
    assert abs(centre_depth_m(obs["fovea"]) - fingertip_depth_m()) < 0.02

    task, state = env.task, env.physics.state
    beside = env.data.site_xpos[env._fingertip] + np.array([0.0, 0.02, 0.0])
    state.mocap_pos[task._mocap_id] = beside
    env.physics.forward()
    seen = env._observe()
    state.mocap_pos[task._mocap_id] = beside + np.array([0.0, 0.3, 0.3])
    env.physics.forward()
    unseen = env._observe()
    # The pixels that the target changes: a blob in the fovea, a pixel or two of the paper's eye.
    fovea_pixels = int(np.sum(np.abs(seen["fovea"][0] - unseen["fovea"][0]) > 0.05))
    eye_pixels = int(np.sum(np.abs(seen["vision"][0] - unseen["vision"][0]) > 0.05))
    assert fovea_pixels >= 20
    assert eye_pixels <= 6
    assert fovea_pixels >= 4 * max(eye_pixels, 1)
    env.close()


def test_vision_history_stacks_the_older_frame():
    env = SimUserEnv(vision=VisionConfig(channels=("depth",), history_s=0.1))
    assert env.observation_space["vision"].shape == (2, 80, 120)
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs["vision"][0], obs["vision"][1])
    frames = [obs["vision"][0]]
    for _ in range(4):
        obs, *_ = env.step(np.ones(26, dtype=np.float32))
        frames.append(obs["vision"][0])
        # 0.1 s at 20 Hz is two steps back.
        np.testing.assert_array_equal(obs["vision"][1], frames[max(len(frames) - 3, 0)])


def test_tactile_reports_a_non_negative_force():
    env = SimUserEnv(vision=False, tactile=True)
    assert env.observation_space["tactile"].shape == (1,)
    obs, _ = env.reset(seed=0)
    assert obs["tactile"][0] == 0.0


def test_unknown_task_lists_the_valid_ones():
    with pytest.raises(ValueError, match="valid tasks: choice_reaction, device, pointing, remote_driving, tracking"):
        SimUserEnv(task="typing")


def test_bad_vision_channels_are_rejected():
    with pytest.raises(ValueError, match="channels"):
        VisionConfig(channels=("depth", "infrared"))


def test_every_task_is_registered_and_import_sim_stays_light():
    import subprocess
    import sys

    import gymnasium

    from sim.registration import env_id
    from sim.tasks import TASKS

    assert set(TASKS) == {"pointing", "tracking", "remote_driving", "choice_reaction", "device"}
    assert [env_id(name) for name in sorted(TASKS)] == [
        "sim/ChoiceReaction-v0", "sim/Device-v0", "sim/Pointing-v0", "sim/RemoteDriving-v0", "sim/Tracking-v0",
    ]  # fmt: skip
    assert all(TASKS[name].env_id in gymnasium.registry for name in TASKS)
    code = "import sys, sim; print('mujoco' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip() == "False"


@pytest.mark.parametrize("relative_to", ["eye", "fingertip"])
def test_target_perception_reports_the_target_offset_and_radius(relative_to):
    env = SimUserEnv(vision=False, target=True, target_relative_to=relative_to)
    obs, _ = env.reset(seed=2)
    origin = env.data.cam("eye").xpos if relative_to == "eye" else env.data.site_xpos[env._fingertip]
    np.testing.assert_allclose(obs["target"][:3], env.task.target_position - origin, atol=1e-6)
    assert obs["target"][3] == pytest.approx(env.task.target_radius_m)
    obs, *_ = env.step(np.ones(26, dtype=np.float32))
    origin = env.data.cam("eye").xpos if relative_to == "eye" else env.data.site_xpos[env._fingertip]
    np.testing.assert_allclose(obs["target"][:3], env.task.target_position - origin, atol=1e-6)


def test_the_fine_view_of_the_target_resolves_the_last_centimetres_and_saturates_beyond():
    env = SimUserEnv(vision=False, target=True, target_relative_to="eye", target_fine_scale_m=0.015)
    obs, _ = env.reset(seed=2)
    assert obs["target"].shape == (7,)
    offset = env.task.target_position - env.data.site_xpos[env._fingertip]
    np.testing.assert_allclose(obs["target"][4:], np.tanh(offset / 0.015), atol=1e-6)
    np.testing.assert_allclose(obs["target"][:3], env.task.target_position - env.data.cam("eye").xpos, atol=1e-6)
    # The target moved onto the fingertip but for a few millimetres: the fine view reads them, sign and size.
    near = env.data.site_xpos[env._fingertip] + np.array([0.004, -0.002, 0.0])
    env.task.target_position = near
    fine = env.perceptions[-2].observe(env.model, env.physics)[4:]
    np.testing.assert_allclose(fine, np.tanh(np.array([0.004, -0.002, 0.0]) / 0.015), atol=1e-6)
    assert 0.2 < fine[0] < 0.3 and -0.15 < fine[1] < -0.1
    with pytest.raises(ValueError, match="fine scale must be positive"):
        SimUserEnv(vision=False, target=True, target_fine_scale_m=-0.01)


def test_target_perception_from_eye_and_fingertip_appends_the_fingertips_offset():
    env = SimUserEnv(vision=False, target=True, target_relative_to="eye_and_fingertip")
    eye_only = SimUserEnv(vision=False, target=True, target_relative_to="eye")
    obs, _ = env.reset(seed=2)
    eye_obs, _ = eye_only.reset(seed=2)
    assert obs["target"].shape == (7,)
    np.testing.assert_allclose(obs["target"][:4], eye_obs["target"], atol=1e-6)
    obs, *_ = env.step(np.ones(26, dtype=np.float32))
    offset = env.task.target_position - env.data.site_xpos[env._fingertip]
    np.testing.assert_allclose(obs["target"][4:], offset, atol=1e-6)
    np.testing.assert_allclose(obs["target"][:3], env.task.target_position - env.data.cam("eye").xpos, atol=1e-6)


def joint_angles(env, names=("elv_angle", "shoulder_elv", "shoulder_rot", "elbow_flexion")):
    return {name: float(env.data.qpos[env.model.joint(BODY_PREFIX + joint_name(name)).qposadr[0]]) for name in names}


def test_start_postures_draw_the_named_joints_within_their_bounds_and_start_the_others_at_rest():
    ranges = {"elv_angle": (-1.2, -0.4), "shoulder_elv": (0.2, 0.6), "elbow_flexion": (1.0, 2.0)}
    env = SimUserEnv(vision=False, start_posture_share=1.0, start_posture_range_rad=ranges)
    drawn = []
    for seed in range(30):
        env.reset(seed=seed)
        angles = joint_angles(env)
        for name, (low, high) in ranges.items():
            assert low <= angles[name] <= high, (name, angles[name])
        assert abs(angles["shoulder_rot"]) <= env.initial_qpos_noise_rad + 1e-9
        drawn.append(angles["elbow_flexion"])
    assert np.std(drawn) > 0.2  # spread over the bounds, not one posture
    half = SimUserEnv(vision=False, start_posture_share=0.5, start_posture_range_rad=ranges)
    away = []
    for seed in range(200):
        half.reset(seed=seed)
        away.append(joint_angles(half)["elbow_flexion"] >= 1.0)
    assert 0.4 < np.mean(away) < 0.6


def test_start_postures_may_be_brought_part_of_the_way_back_to_rest():
    ranges = {"elbow_flexion": (1.0, 2.0), "shoulder_elv": (0.4, 0.8)}
    drawn, halfway, home = (
        SimUserEnv(
            vision=False, start_posture_share=1.0, start_posture_range_rad=ranges, start_posture_toward_rest=share
        )
        for share in (0.0, 0.5, 1.0)
    )
    still = SimUserEnv(vision=False, initial_qpos_noise_rad=0.0)
    still.reset(seed=0)
    rest = joint_angles(still)
    for seed in range(10):
        angles = []
        for env in (drawn, halfway, home):
            env.reset(seed=seed)
            angles.append(joint_angles(env))
        for name in ranges:
            assert angles[1][name] == pytest.approx((angles[0][name] + rest[name]) / 2)  # the same draw, half way
            assert angles[2][name] == pytest.approx(rest[name])
    halfway.set_start_posture_toward_rest(1.0)  # what training sets between rollouts
    halfway.reset(seed=0)
    assert joint_angles(halfway)["elbow_flexion"] == pytest.approx(rest["elbow_flexion"])
    with pytest.raises(ValueError, match=r"a share of the way to rest, 0 to 1, not 1\.5"):
        halfway.set_start_posture_toward_rest(1.5)


def test_without_start_postures_the_seeded_resets_are_unchanged():
    plain = SimUserEnv(vision=False)
    idle = SimUserEnv(vision=False, start_posture_share=0.0, start_posture_range_rad={"elbow_flexion": (1.0, 2.0)})
    for seed in (0, 1):
        a, b = plain.reset(seed=seed)[0], idle.reset(seed=seed)[0]
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
    with pytest.raises(ValueError, match="unknown joints: \\['wrist'\\]"):
        SimUserEnv(vision=False, start_posture_range_rad={"wrist": (0.0, 1.0)})


def test_a_runs_start_postures_are_for_training_its_evaluations_start_at_rest():
    posture = StartPostureSettings(share=1.0, elbow_flexion_deg=(60.0, 120.0))
    config = RunConfig(training=TrainingSettings(start_posture=posture))
    training, evaluation = make_env(config, training=True), make_env(config)
    training.reset(seed=3)
    evaluation.reset(seed=3)
    assert np.radians(60) <= joint_angles(training)["elbow_flexion"] <= np.radians(120)
    assert abs(joint_angles(evaluation)["elbow_flexion"]) <= evaluation.initial_qpos_noise_rad + 1e-9
