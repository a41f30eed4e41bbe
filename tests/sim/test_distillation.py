"""Distillation (DAgger) on a tiny budget: the files of a run, resuming it, what it refuses, and that it learns."""

import dataclasses
import json
import threading

import numpy as np
import pytest
import torch
from gymnasium import spaces

from sim.config import (
    ConfigError,
    DistillationSettings,
    PerceptionSettings,
    PPOSettings,
    RunConfig,
    TrainingSettings,
    load_config,
)
from sim.control import ControlConfig
from sim.distillation import StateBuffer, _update, as_absolute, distill, mean_action, pinned_teacher, teacher_action
from sim.perception import FoveaConfig, VisionConfig, colour_planes
from sim.start_user import resolve_start_user, sha256_file
from sim.training import SimUserExtractor, SpatialKeypoints, make_env
from sim.user import SHIPPED_USERS, latest_checkpoint, load_user

#: The pointing user shipped from f14cbef to the issue 15 user: relative control at 100 Hz, the paper's targets.
TEACHER = "git:f14cbef978b33d77a6a65bb7f8641ce0e45abe6e:sim/users/pointing"
TEACHER_FOLDER = resolve_start_user(TEACHER)
TEACHER_POLICY = TEACHER_FOLDER / "policy.zip"


def student_config(total_steps=80, **distillation):
    """A seeing student of TEACHER (100 Hz): depth, proprioception, stateful information."""
    return RunConfig(
        task="pointing",
        task_params={"targets_per_episode": 1},
        action_rate_hz=100.0,
        perception=PerceptionSettings(target=False, vision=VisionConfig()),
        ppo=PPOSettings(n_envs=2, n_steps=64, batch_size=64, net_arch=(32, 32), vector_features=32, cnn_features=32),
        training=TrainingSettings(total_steps=total_steps, seed=4, checkpoint_every_steps=40),
        distillation=DistillationSettings(
            **{"rollout_steps": 10, "updates_per_rollout": 2, "batch_size": 8, "buffer_size": 50, **distillation}
        ),
    )


def metrics(run_dir):
    return [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]


def test_a_distilled_student_is_a_user_with_its_teacher_pinned(tmp_path):
    result = distill(student_config(mixing_steps=40), tmp_path, teacher=TEACHER, threads=1)
    assert result.steps_done == 80 and not result.stopped
    saved = load_config(tmp_path / "config.toml")
    assert saved.distillation.teacher == TEACHER  # a commit pins it already; a moving name gets the checksum
    shipped = SHIPPED_USERS / "pointing"
    assert pinned_teacher("pointing", shipped) == f"pointing@sha256:{sha256_file(shipped / 'policy.zip')}"
    lines = metrics(tmp_path)
    assert [line["step"] for line in lines] == [20, 40, 60, 80]
    # The mixing falls from all teacher to none over 40 steps and stays there.
    assert [line["teacher_mixing"] for line in lines] == [1.0, 0.5, 0.0, 0.0]
    assert all(line["loss"] > 0 for line in lines)
    assert {"success_rate", "student_success_rate", "student_episodes", "episodes", "steps_per_s"} <= set(lines[0])
    for line in lines:  # the student's own figure says how many episodes it averages
        assert 0 <= line["student_episodes"] <= min(100, line["episodes"])
        assert (line["student_success_rate"] is None) == (line["student_episodes"] == 0)
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == [
        "distill_40.pt", "distill_80.pt", "step_40.zip", "step_80.zip", "vecnormalize_40.pkl", "vecnormalize_80.pkl",
    ]  # fmt: skip
    # The student loads and acts as any trained user: it sees, and it does not read the target.
    user = load_user(tmp_path)
    assert set(user.policy.observation_space.spaces) == {"proprioception", "vision", "stateful"}
    assert user.normalization.norm_obs_keys == ["proprioception", "stateful"]
    teacher = load_user(TEACHER_FOLDER)
    assert torch.equal(user.policy.policy.log_std, teacher.policy.policy.log_std)


def test_a_stopped_distillation_resumes_where_it_stopped(tmp_path):
    stop = threading.Event()
    config = student_config(total_steps=120)

    def stop_after_first(progress):
        stop.set()

    first = distill(config, tmp_path, teacher=TEACHER, hooks=[stop_after_first], threads=1, stop=stop)
    # The flag ends the rollout at the step it is seen: the first rollout's steps and one more step.
    assert first.stopped and first.policy is None and first.steps_done == 22
    assert latest_checkpoint(tmp_path)[0] == 22
    state = torch.load(tmp_path / "checkpoints" / "distill_22.pt", weights_only=True)
    assert state["steps"] == 22 and state["optimiser"]["state"]
    second = distill(config, tmp_path, teacher=TEACHER, resume=True, threads=1)
    assert not second.stopped and second.steps_done >= 120 and (tmp_path / "policy.zip").exists()
    steps = [line["step"] for line in metrics(tmp_path)]
    assert steps == sorted(steps) and steps[0] == 20 and steps[-1] == second.steps_done
    with pytest.raises(ConfigError, match="already holds a run"):
        distill(config, tmp_path, teacher=TEACHER, threads=1)
    with pytest.raises(ConfigError, match="differs from the one"):
        distill(student_config(total_steps=200), tmp_path, teacher=TEACHER, resume=True, threads=1)


def test_a_distillation_with_a_wall_time_limit_ends_as_a_user_when_its_parts_add_up_to_it(tmp_path):
    """A limit of a microsecond ends the run after its first rollout with the policy written; a resumed run counts
    the wall time of its earlier parts (kept in the checkpoint), so it ends after one more rollout."""
    quick = student_config(total_steps=10_000, wall_time_limit_s=1e-6)
    result = distill(quick, tmp_path / "quick", teacher=TEACHER, threads=1)
    assert result.out_of_time and not result.stopped and result.steps_done == 20
    assert result.policy == tmp_path / "quick" / "policy.zip" and load_user(tmp_path / "quick").policy is not None

    stop = threading.Event()
    hour = student_config(total_steps=10_000, wall_time_limit_s=3600)
    first = distill(hour, tmp_path / "hour", teacher=TEACHER, hooks=[lambda progress: stop.set()], threads=1, stop=stop)
    assert first.stopped and not first.out_of_time and first.steps_done == 22
    path = tmp_path / "hour" / "checkpoints" / "distill_22.pt"
    state = torch.load(path, weights_only=True)
    assert 0 < state["wall_s"] < 3600
    torch.save({**state, "wall_s": 3599.99}, path)  # as if the first part had taken the hour but a moment
    second = distill(hour, tmp_path / "hour", teacher=TEACHER, resume=True, threads=1)
    assert second.out_of_time and second.steps_done == 42 and (tmp_path / "hour" / "policy.zip").exists()
    assert torch.load(tmp_path / "hour" / "checkpoints" / "distill_42.pt", weights_only=True)["wall_s"] > 3600


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"perception": PerceptionSettings(target=True, vision=VisionConfig())}, "observes the target directly"),
        ({"action_rate_hz": 20.0}, r"the teacher acts at 100 Hz, the student at 20 Hz \(set action_rate_hz = 100\)"),
        ({"task": "tracking", "task_params": {}}, "the teacher does 'pointing', the student 'tracking'"),
    ],
)
def test_a_student_that_cannot_learn_from_the_teacher_is_refused(tmp_path, change, message):
    with pytest.raises(ConfigError, match=message):
        distill(dataclasses.replace(student_config(), **change), tmp_path / "run", teacher=TEACHER, threads=1)


def test_a_buffer_that_would_not_fit_in_memory_is_refused_before_anything_is_written(tmp_path):
    """A state of the paper's eye is 9,600 float16 pixels beside the vectors: 10 million of them (about 200 GB)
    fit no machine here; the error says how many would, and the run folder stays unwritten."""
    too_many = r"buffer_size = 10000000 states of 19 kB would take 19\d\.\d GB, more than half"
    with pytest.raises(ConfigError, match=too_many):
        distill(student_config(buffer_size=10_000_000), tmp_path / "run", teacher=TEACHER, threads=1)
    assert not (tmp_path / "run").exists()
    space = spaces.Dict({"vision": spaces.Box(-1, 1, (1, 80, 120)), "stateful": spaces.Box(-1, 1, (4,))})
    state = 2 * 9600 + 4 * 4 + 4 * 26
    with pytest.raises(ConfigError, match=f"set it to {int(0.5 * 10**9 // state)} or fewer"):
        StateBuffer(space, 26, capacity=30_000, memory_bytes=10**9)
    assert StateBuffer(space, 26, capacity=25_000, memory_bytes=10**9).capacity == 25_000


def test_the_buffer_keeps_colour_exactly_in_a_byte_and_depth_in_half_a_float():
    """An eye seeing colour and depth with its older frame (r, g, b, depth, then the same 100 ms earlier): the
    buffer gives back the eye's colour values exactly and its depth within float16, each plane where it was,
    in 3 + 2 bytes a pixel of a frame instead of 4 x 2."""
    config = VisionConfig(channels=("depth", "r", "g", "b"), width_px=6, height_px=4, history_s=0.1)
    assert colour_planes(config, 8) == [0, 1, 2, 4, 5, 6]
    rng = np.random.default_rng(5)
    levels = rng.integers(0, 256, size=(10, 8, 4, 6), dtype=np.uint8)
    image = levels.astype(np.float32) / 127.5 - 1.0  # as the eye makes a colour plane
    image[:, [3, 7]] = rng.uniform(-1, 1, size=(10, 2, 4, 6))
    obs = {"vision": image, "stateful": rng.normal(size=(10, 4)).astype(np.float32)}
    space = spaces.Dict({"vision": spaces.Box(-1, 1, (8, 4, 6)), "stateful": spaces.Box(-np.inf, np.inf, (4,))})
    buffer = StateBuffer(space, 2, capacity=10, colour_planes={"vision": colour_planes(config, 8)})
    assert buffer.state_bytes == 6 * 24 + 2 * 2 * 24 + 4 * 4 + 4 * 2
    buffer.add(obs, np.arange(20, dtype=np.float32).reshape(10, 2))
    sampled, actions = buffer.sample(50, np.random.default_rng(0))
    rows = actions[:, 0].astype(int) // 2
    assert sampled["vision"].dtype == np.float32
    assert np.array_equal(sampled["vision"][:, colour_planes(config, 8)], image[rows][:, colour_planes(config, 8)])
    np.testing.assert_allclose(sampled["vision"][:, [3, 7]], image[rows][:, [3, 7]], atol=1e-3)
    assert not np.array_equal(sampled["vision"][:, [3, 7]], image[rows][:, [3, 7]])  # depth: float16, not exact
    assert np.array_equal(sampled["stateful"], obs["stateful"][rows])


def test_the_teacher_is_named_and_must_be_the_configs(tmp_path):
    with pytest.raises(ConfigError, match="name the teacher"):
        distill(student_config(), tmp_path / "a", threads=1)
    pinned = student_config(teacher="tracking")
    with pytest.raises(ConfigError, match=f"a different user from '{TEACHER}'"):
        distill(pinned, tmp_path / "b", teacher=TEACHER, threads=1)
    with pytest.raises(ValueError, match=r"teacher_mixing takes \[start, final\]"):
        DistillationSettings(teacher_mixing=(1.0,))


def test_a_student_with_a_fovea_sees_through_both_eyes_and_learns_from_what_its_fovea_sees(tmp_path):
    """The foveal view is a second image with a CNN of its own; neither image is normalised; what the fovea sees
    moves the student's action, and the fovea's encoder learns."""
    config = student_config(total_steps=40)
    config = dataclasses.replace(
        config, perception=dataclasses.replace(config.perception, fovea=FoveaConfig(width_px=32, height_px=32))
    )
    distill(config, tmp_path, teacher=TEACHER, threads=1)
    user = load_user(tmp_path)
    space = user.policy.observation_space
    assert set(space.spaces) == {"proprioception", "vision", "fovea", "stateful"}
    assert space["fovea"].shape == (1, 32, 32)
    assert user.normalization.norm_obs_keys == ["proprioception", "stateful"]
    extractor = user.policy.policy.features_extractor
    assert extractor.fovea_cnn is not None and extractor.cnn is not None
    assert extractor.features_dim == 32 * 3
    # What the fovea sees moves the action, and an update on labels it alone predicts moves its encoder.
    rng = np.random.default_rng(0)
    obs = {key: rng.uniform(-1, 1, size=(64, *box.shape)).astype(np.float32) for key, box in space.spaces.items()}
    other = {**obs, "fovea": -obs["fovea"]}
    student, normalization = user.policy, user.normalization
    acting = mean_action(student, normalization.normalize_obs(obs)).numpy()
    assert np.abs(acting - mean_action(student, normalization.normalize_obs(other)).numpy()).max() > 1e-4
    buffer = StateBuffer(space, 26, capacity=64)
    buffer.add(obs, np.tile(np.tanh(obs["fovea"].mean(axis=(1, 2, 3)))[:, None], (1, 26)).astype(np.float32))
    before = [p.detach().clone() for p in extractor.fovea_cnn.parameters()]
    optimiser = torch.optim.Adam(student.policy.parameters(), lr=1e-3)
    _update(student, optimiser, buffer, normalization, DistillationSettings(updates_per_rollout=3, batch_size=16), rng)
    assert any(not torch.equal(b, p) for b, p in zip(before, extractor.fovea_cnn.parameters(), strict=True))
    assert load_config(tmp_path / "config.toml").perception.fovea == FoveaConfig(width_px=32, height_px=32)


def test_the_keypoint_head_reads_where_a_feature_is_wherever_it_is():
    """A spatial soft-argmax gives a lone peak's place in the map, in [-1, 1] from left to right and top to
    bottom, and the peak's value; a student config's ppo.cnn_head picks it and a saved student keeps it."""
    head = SpatialKeypoints(2)
    maps = torch.zeros(1, 2, 9, 13)
    maps[0, 0, 0, 12] = 50.0  # top right
    maps[0, 1, 6, 3] = 50.0  # two thirds down, a quarter across
    x, y, value = head(maps).reshape(3, 2)
    assert torch.allclose(x, torch.tensor([1.0, -0.5]), atol=1e-3)
    assert torch.allclose(y, torch.tensor([-1.0, 0.5]), atol=1e-3)
    assert torch.allclose(value, torch.tensor([50.0, 50.0]), atol=1e-2)


def test_a_student_may_read_its_images_with_keypoints(tmp_path):
    config = student_config(total_steps=20)
    config = dataclasses.replace(config, ppo=dataclasses.replace(config.ppo, cnn_head="keypoints"))
    distill(config, tmp_path, teacher=TEACHER, threads=1)
    user = load_user(tmp_path)
    encoder = user.policy.policy.features_extractor.cnn
    assert any(isinstance(module, SpatialKeypoints) for module in encoder.modules())
    assert load_config(tmp_path / "config.toml").ppo.cnn_head == "keypoints"


@pytest.mark.parametrize("cnn_head", ["flatten", "keypoints"])
def test_the_images_memory_layout_changes_neither_the_features_nor_their_gradients(cnn_head):
    """The CNNs read their images channels-last (a faster gradient step on a CPU): the same weights give the
    same features and the same gradients as in the default layout, and the weights keep their names."""
    space = spaces.Dict(
        {
            "vision": spaces.Box(-1.0, 1.0, shape=(4, 40, 60), dtype=np.float32),
            "fovea": spaces.Box(-1.0, 1.0, shape=(4, 32, 32), dtype=np.float32),
            "proprioception": spaces.Box(-1.0, 1.0, shape=(12,), dtype=np.float32),
        }
    )
    batch = {key: torch.rand(5, *box.shape) * 2 - 1 for key, box in space.spaces.items()}
    results = {}
    for channels_last in (True, False):
        torch.manual_seed(0)
        extractor = SimUserExtractor(space, cnn_head=cnn_head, channels_last=channels_last)
        features = extractor(batch)
        features.square().sum().backward()
        gradients = {name: p.grad.clone() for name, p in extractor.named_parameters()}
        results[channels_last] = features.detach(), gradients
    (fast, fast_grads), (plain, plain_grads) = results[True], results[False]
    assert torch.allclose(fast, plain, atol=1e-5) and fast.abs().mean() > 0.01
    assert fast_grads.keys() == plain_grads.keys()
    for name, gradient in fast_grads.items():
        assert torch.allclose(gradient, plain_grads[name], rtol=1e-4, atol=1e-5), name


def test_the_student_learns_the_teachers_actions_on_the_gathered_states(tmp_path):
    """On a fixed buffer of states labelled by a random linear map of the proprioception, the loss falls."""
    distill(student_config(total_steps=20), tmp_path, teacher=TEACHER, threads=1)
    user = load_user(tmp_path)
    student, normalization = user.policy, user.normalization
    space = student.observation_space
    assert isinstance(space, spaces.Dict)
    rng = np.random.default_rng(0)
    buffer = StateBuffer(space, 26, capacity=256)
    obs = {key: rng.uniform(-1, 1, size=(256, *box.shape)).astype(np.float32) for key, box in space.spaces.items()}
    labels = np.tanh(obs["proprioception"] @ rng.normal(0, 0.3, size=(space["proprioception"].shape[0], 26)))
    buffer.add(obs, labels.astype(np.float32))
    assert buffer.size == 256

    def loss() -> float:
        predicted = mean_action(student, normalization.normalize_obs(obs)).numpy()
        return float(np.mean((predicted - labels) ** 2))

    before = loss()
    optimiser = torch.optim.Adam(student.policy.parameters(), lr=3e-3)
    settings = DistillationSettings(updates_per_rollout=60, batch_size=64)
    _update(student, optimiser, buffer, normalization, settings, rng)
    assert loss() < 0.5 * before


# -- the decoupled route: the teacher's policy acts on an estimate of the target ---------------------------------
def test_the_decoupled_student_is_the_teachers_policy_behind_an_estimate_of_the_target(tmp_path):
    distill(student_config(learns="target", mixing_steps=40), tmp_path, teacher=TEACHER, threads=1)
    lines = metrics(tmp_path)
    assert all(line["target_error_cm"] > 0 and line["target_error_p90_cm"] >= line["target_error_cm"] for line in lines)
    user, teacher = load_user(tmp_path), load_user(TEACHER_FOLDER)
    assert set(user.policy.observation_space.spaces) == {"proprioception", "vision", "stateful"}
    # The teacher's weights, statistics and noise are kept as they were: only the estimator learnt.
    ours, theirs = user.policy.policy.state_dict(), teacher.policy.policy.state_dict()
    for name, value in theirs.items():
        for prefix in ("features_extractor.", "pi_features_extractor.", "vf_features_extractor."):
            name = name.replace(prefix, f"{prefix}teacher.", 1) if name.startswith(prefix) else name
        assert torch.equal(ours[name], value), name
    for key in ("proprioception", "stateful"):
        assert np.array_equal(user.normalization.obs_rms[key].mean, teacher.normalization.obs_rms[key].mean)
    assert not user.normalization.training

    # Given the true target in place of its estimate, the student takes the teacher's action.
    rng = np.random.default_rng(1)
    raw = {key: rng.uniform(-0.5, 0.5, size=(4, *box.shape)).astype(np.float32)
           for key, box in teacher.policy.observation_space.spaces.items()}  # fmt: skip
    raw["target"][:, 3] = 0.05
    expected = teacher_action(teacher, raw)
    extractor = user.policy.policy.features_extractor
    true_target = torch.as_tensor(teacher.normalization.normalize_obs(raw)["target"])
    extractor.estimate = lambda observations: true_target
    seen = {key: raw[key] for key in ("proprioception", "stateful")}
    seen["vision"] = np.zeros((4, *user.policy.observation_space["vision"].shape), dtype=np.float32)
    acted = np.clip(mean_action(user.policy, user.normalization.normalize_obs(seen)).numpy(), -1, 1)
    np.testing.assert_allclose(acted, expected, atol=1e-5)


def test_the_decoupled_route_needs_the_teachers_observations_less_the_target(tmp_path):
    config = student_config(learns="target")
    touching = dataclasses.replace(config, perception=dataclasses.replace(config.perception, tactile=True))
    with pytest.raises(ConfigError, match=r"observe what the teacher does less the target, plus the eye"):
        distill(touching, tmp_path / "run", teacher=TEACHER, threads=1)


def test_the_estimate_of_the_target_learns_on_the_gathered_states(tmp_path):
    """On a fixed buffer of states whose target is a linear map of the proprioception, the estimate's loss falls."""
    distill(student_config(total_steps=20, learns="target"), tmp_path, teacher=TEACHER, threads=1)
    user = load_user(tmp_path)
    student, normalization = user.policy, user.normalization
    space = student.observation_space
    rng = np.random.default_rng(0)
    buffer = StateBuffer(space, 4, capacity=256)
    obs = {key: rng.uniform(-1, 1, size=(256, *box.shape)).astype(np.float32) for key, box in space.spaces.items()}
    labels = (obs["proprioception"] @ rng.normal(0, 0.3, size=(space["proprioception"].shape[0], 4))).astype(np.float32)
    buffer.add(obs, labels)
    extractor = student.policy.features_extractor
    teacher_before = {k: v.clone() for k, v in extractor.teacher.state_dict().items()}

    def loss() -> float:
        tensors = student.policy.obs_to_tensor(normalization.normalize_obs(obs))[0]
        with torch.no_grad():
            return float(torch.mean((extractor.estimate(tensors) - torch.as_tensor(labels)) ** 2))

    before = loss()
    optimiser = torch.optim.Adam(extractor.estimator.parameters(), lr=3e-3)
    _update(
        student,
        optimiser,
        buffer,
        normalization,
        DistillationSettings(learns="target", updates_per_rollout=60, batch_size=64),
        rng,
    )
    assert loss() < 0.5 * before
    assert all(torch.equal(value, teacher_before[key]) for key, value in extractor.teacher.state_dict().items())


# -- relearning a relative-control user under absolute control ---------------------------------------------------
def absolute_student(total_steps=40):
    """TEACHER's own config under absolute control: it observes what the teacher observes."""
    teacher = load_user(TEACHER_FOLDER).config
    return dataclasses.replace(
        teacher,
        control=dataclasses.replace(teacher.control, mode="absolute"),
        ppo=PPOSettings(n_envs=2, n_steps=64, batch_size=64, net_arch=(32, 32), vector_features=32),
        training=TrainingSettings(total_steps=total_steps, seed=4, checkpoint_every_steps=40),
        curriculum=(),
        distillation=DistillationSettings(rollout_steps=10, updates_per_rollout=2, batch_size=8, buffer_size=50),
    )


def test_the_teachers_relative_actions_become_the_absolute_actions_of_the_same_movement():
    """The teacher acting through the conversion under absolute control moves the arm as it does under its own."""
    teacher = load_user(TEACHER_FOLDER)
    relative_env = make_env(teacher.config)
    absolute_env = make_env(dataclasses.replace(teacher.config, control=ControlConfig(mode="absolute")))
    obs_relative, _ = relative_env.reset(seed=11)
    obs_absolute, _ = absolute_env.reset(seed=11)
    for _ in range(60):
        batch = {key: value[None] for key, value in obs_relative.items()}
        action = teacher_action(teacher, batch)
        converted = as_absolute(action, batch["proprioception"])
        assert np.all(np.abs(converted) <= 1.0)
        obs_relative, *_ = relative_env.step(action[0])
        obs_absolute, *_ = absolute_env.step(converted[0])
    # 60 steps at 100 Hz: the fingertip (the last three proprioception values) where the teacher's own took it.
    np.testing.assert_allclose(obs_absolute["proprioception"][-3:], obs_relative["proprioception"][-3:], atol=1e-3)
    moved = np.linalg.norm(obs_relative["proprioception"][-3:] - relative_env.reset(seed=11)[0]["proprioception"][-3:])
    assert moved > 0.05


def test_a_relative_user_relearnt_under_absolute_control_observes_what_it_observed(tmp_path):
    result = distill(absolute_student(), tmp_path, teacher=TEACHER, threads=1)
    assert result.steps_done == 40 and result.policy is not None
    user = load_user(tmp_path)
    assert user.config.control.mode == "absolute" and user.config.perception.target
    # The same noise in excitation: an absolute action's unit is half an excitation's.
    teacher = load_user(TEACHER_FOLDER)
    np.testing.assert_allclose(
        user.policy.policy.log_std.detach().numpy(), teacher.policy.policy.log_std.detach().numpy() + np.log(2.0)
    )
    # The student regressed onto the converted labels.
    assert metrics(tmp_path)[-1]["loss"] > 0


@pytest.mark.parametrize("mode", ["absolute", "relative"])
def test_only_the_control_mode_may_differ_from_the_teachers(tmp_path, mode):
    config = dataclasses.replace(absolute_student(), control=ControlConfig(mode=mode, effort_weight=0.01))
    with pytest.raises(ConfigError, match=r"differs from the student's \(copy the teacher's"):
        distill(config, tmp_path / "run", teacher=TEACHER, threads=1)


def test_a_student_relearning_the_control_learns_actions_not_the_target(tmp_path):
    config = absolute_student()
    config = dataclasses.replace(config, distillation=dataclasses.replace(config.distillation, learns="target"))
    with pytest.raises(ConfigError, match='learns the teacher\'s excitations: set learns = "actions"'):
        distill(config, tmp_path / "run", teacher=TEACHER, threads=1)
