import dataclasses
import json
import math
import pickle
import threading
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

from sim.config import (
    ConfigError,
    CurriculumPoint,
    PerceptionSettings,
    PPOSettings,
    RunConfig,
    StartPostureSettings,
    TrainingSettings,
)
from sim.distillation import mean_action
from sim.tasks.base import TrialEvents
from sim.training import (
    BoundedPPO,
    Curriculum,
    EpisodeStatsCallback,
    _wrap,
    make_env,
    make_model,
    make_vec_env,
    train,
)
from sim.user import latest_checkpoint, load_user

ROLLOUT = 2 * 64  # n_envs * n_steps below


def tiny_config(total_steps=4 * ROLLOUT):
    return RunConfig(
        task_params={"targets_per_episode": 3},
        ppo=PPOSettings(n_envs=2, n_steps=64, batch_size=64, n_epochs=1, net_arch=(32, 32), vector_features=32),
        training=TrainingSettings(total_steps=total_steps, seed=3, checkpoint_every_steps=ROLLOUT),
    )


def adam_steps(model: PPO) -> int:
    state = model.policy.optimizer.state_dict()["state"]
    return int(next(iter(state.values()))["step"])


def test_curriculum_interpolates_numbers_and_holds_at_the_ends():
    curriculum = Curriculum([CurriculumPoint(100, {"r": 0.15, "v": "a"}), CurriculumPoint(300, {"r": 0.05, "v": "b"})])
    assert curriculum.params_at(0) == {"r": 0.15, "v": "a"}
    assert curriculum.params_at(200)["r"] == pytest.approx(0.10)
    assert curriculum.params_at(200)["v"] == "a"
    assert curriculum.params_at(300) == {"r": 0.05, "v": "b"}
    assert curriculum.params_at(10_000) == {"r": 0.05, "v": "b"}
    assert Curriculum([]).params_at(5) == {}


def test_episode_statistics_count_trials_from_the_task_events():
    episodes = EpisodeStatsCallback(TrialEvents(success=("hit",), failure=("timeout", "wrong_press")))
    episodes.init_callback(SimpleNamespace(get_env=lambda: SimpleNamespace(num_envs=2), logger=None, num_timesteps=0))
    episodes.on_training_start({}, {})
    steps = [
        # The second env's first episode ends without a trial: it has a return but no success rate.
        ([{"hit": True}, {"episode": {"r": -1.0, "l": 1}}], [False, True]),
        ([{"timeout": True}, {"wrong_press": True}], [False, False]),
        ([{"episode": {"r": 2.0, "l": 3}}, {"timeout": True, "episode": {"r": 0.5, "l": 2}}], [True, True]),
    ]
    for infos, dones in steps:
        episodes.update_locals({"infos": infos, "dones": dones})
        assert episodes.on_step()
    assert episodes.success_rates == [0.5, 0.0]  # one hit in two trials; no hit in two
    assert episodes.recent() == {"episode_return": 0.5, "success_rate": 0.25, "episode_length": 2.0, "episodes": 3}
    assert episodes.recent(episodes=1) == {
        "episode_return": 0.5,
        "success_rate": 0.0,
        "episode_length": 2.0,
        "episodes": 3,
    }


def test_stop_flag_then_resume_continues_step_count_and_optimiser(tmp_path):
    config = tiny_config()
    stop = threading.Event()
    seen = []

    def stop_after_two_rollouts(progress):
        seen.append(progress.steps_done)
        if progress.steps_done >= 2 * ROLLOUT:
            stop.set()

    first = train(config, tmp_path, hooks=[stop_after_two_rollouts], stop=stop)
    assert first.stopped and first.policy is None
    step, path = latest_checkpoint(tmp_path)
    assert step == first.steps_done and 2 * ROLLOUT <= step < 3 * ROLLOUT + 2
    at_stop = PPO.load(path, device="cpu")
    assert at_stop.num_timesteps == step
    optimiser_steps_at_stop = adam_steps(at_stop)
    assert optimiser_steps_at_stop == 2 * (ROLLOUT // 64)  # two updates of two minibatches

    resumed_from = []
    second = train(config, tmp_path, resume=True, hooks=[lambda p: resumed_from.append(p.steps_done)])
    total = config.training.total_steps
    rollouts_after = math.ceil((total - step) / ROLLOUT)
    # SB3 trains in whole rollouts, counting on from the checkpoint's step.
    assert not second.stopped and second.steps_done == step + rollouts_after * ROLLOUT
    assert resumed_from[0] > step  # counting on from the checkpoint, not from zero
    final = PPO.load(second.policy, device="cpu")
    # The optimiser state came back too: its step counter continued instead of restarting.
    assert adam_steps(final) == optimiser_steps_at_stop + rollouts_after * 2
    steps_logged = [json.loads(line)["step"] for line in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert steps_logged == sorted(steps_logged) and steps_logged[-1] == second.steps_done


def test_run_folder_records_config_versions_and_metrics(tmp_path):
    result = train(tiny_config(total_steps=ROLLOUT), tmp_path)
    assert (tmp_path / "policy.zip").exists() and (tmp_path / "vecnormalize.pkl").exists()
    assert result.policy == tmp_path / "policy.zip"
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["seed"] == 3 and {"mujoco", "stable-baselines3", "torch", "simuser"} <= set(run["versions"])
    assert "total_steps = 128" in (tmp_path / "config.toml").read_text()
    metric = json.loads((tmp_path / "metrics.jsonl").read_text().splitlines()[-1])
    assert {"step", "episode_return", "success_rate", "episode_length", "steps_per_s"} <= set(metric)
    assert metric["steps_per_s"] > 0


def test_progress_never_reports_a_negative_eta_when_the_last_rollout_overshoots(tmp_path):
    seen = []
    result = train(tiny_config(total_steps=ROLLOUT - 28), tmp_path, hooks=[seen.append])
    assert result.steps_done == ROLLOUT  # whole rollouts only
    assert seen[-1].steps_done == ROLLOUT and seen[-1].eta_s == 0


def test_threads_bound_pytorch_and_are_checked(tmp_path):
    threads_seen = []
    before = torch.get_num_threads()
    try:
        train(tiny_config(total_steps=ROLLOUT), tmp_path / "one", threads=1,
              hooks=[lambda progress: threads_seen.append(torch.get_num_threads())])  # fmt: skip
    finally:
        torch.set_num_threads(before)
    assert threads_seen and set(threads_seen) == {1}
    with pytest.raises(ConfigError, match="threads must be at least 1"):
        train(tiny_config(total_steps=ROLLOUT), tmp_path / "none", threads=0)
    assert not (tmp_path / "none").exists()


def test_refuses_to_overwrite_a_run_or_resume_with_another_config(tmp_path):
    train(tiny_config(total_steps=ROLLOUT), tmp_path)
    with pytest.raises(ConfigError, match="already holds a run"):
        train(tiny_config(total_steps=ROLLOUT), tmp_path)
    with pytest.raises(ConfigError, match="differs"):
        train(tiny_config(total_steps=2 * ROLLOUT), tmp_path, resume=True)


def test_init_from_starts_a_new_run_with_a_trained_users_weights_and_statistics(tmp_path):
    source = tmp_path / "source"
    train(tiny_config(total_steps=ROLLOUT), source)
    base = tiny_config()
    config = dataclasses.replace(
        base, training=dataclasses.replace(base.training, total_steps=0, init_from=str(source))
    )
    train(config, tmp_path / "tuned")
    trained, tuned = (PPO.load(folder / "policy.zip", device="cpu") for folder in (source, tmp_path / "tuned"))
    fresh = train(dataclasses.replace(config, training=dataclasses.replace(config.training, init_from="")),
                  tmp_path / "fresh")  # fmt: skip
    fresh_model = PPO.load(fresh.policy, device="cpu")
    for name, weights in trained.policy.state_dict().items():
        assert torch.equal(weights, tuned.policy.state_dict()[name]), name
    assert any(not torch.equal(w, fresh_model.policy.state_dict()[n]) for n, w in trained.policy.state_dict().items())
    with open(source / "vecnormalize.pkl", "rb") as a, open(tmp_path / "tuned" / "vecnormalize.pkl", "rb") as b:
        source_stats, tuned_stats = pickle.load(a), pickle.load(b)
    assert source_stats.obs_rms["proprioception"].count == tuned_stats.obs_rms["proprioception"].count > 1
    np.testing.assert_array_equal(
        source_stats.obs_rms["proprioception"].mean, tuned_stats.obs_rms["proprioception"].mean
    )


def _tiny(task, perception, **training):
    base = tiny_config(total_steps=ROLLOUT)
    return dataclasses.replace(
        base, task=task, task_params={}, perception=perception, training=dataclasses.replace(base.training, **training)
    )


def test_init_partial_reuses_a_reaching_user_for_another_task(tmp_path):
    # A tracking user (proprioception, target with velocity) starts a choice-reaction run that also
    # observes touch and the stimuli left, and whose target observation has no velocity.
    source, run = tmp_path / "tracking", tmp_path / "choice"
    train(_tiny("tracking", PerceptionSettings(target=True, target_relative_to="fingertip", stateful=False)), source)
    perception = PerceptionSettings(target=True, target_relative_to="fingertip", tactile=True, stateful=True)
    train(_tiny("choice_reaction", perception, total_steps=0, init_from=str(source), init_partial=True), run)
    theirs, ours = load_user(str(source)), load_user(str(run))
    assert list(ours.policy.observation_space.spaces) == ["proprioception", "stateful", "tactile", "target"]
    mine, original = ours.policy.policy.state_dict(), theirs.policy.policy.state_dict()
    encoder = "features_extractor.vector.0.weight"
    # Columns: proprioception 0-43, stateful 44, tactile 45, target 46-49 here; 0-43 and 44-50 there.
    assert torch.equal(mine[encoder][:, :44], original[encoder][:, :44])
    assert torch.equal(mine[encoder][:, 46:49], original[encoder][:, 44:47])  # the target's position
    for column in (44, 45, 49):  # stateful, tactile, and the radius, which is constant when tracking
        assert not mine[encoder][:, column].any(), column
    reused = ("log_std", "mlp_extractor.policy_net.0.weight", "action_net.weight", "features_extractor.vector.0.bias")
    for name in reused:
        assert torch.equal(mine[name], original[name]), name
    assert not torch.equal(mine["value_net.weight"], original["value_net.weight"])  # other rewards
    np.testing.assert_array_equal(
        ours.normalization.obs_rms["target"].mean[:3], theirs.normalization.obs_rms["target"].mean[:3]
    )
    assert ours.normalization.obs_rms["tactile"].var[0] == 1.0

    # It acts as the tracking user does: same proprioception and target position, the tracking
    # user's velocity and radius at their means (no contribution there), anything in the new inputs.
    env = make_env(theirs.config)
    obs, _ = env.reset(seed=4)
    stats = theirs.normalization.obs_rms["target"]
    obs["target"][3:] = stats.mean[3:]
    new_obs = {
        "proprioception": obs["proprioception"],
        "stateful": np.array([0.3], dtype=np.float32),
        "tactile": np.array([2.0], dtype=np.float32),
        "target": np.append(obs["target"][:3], 0.03).astype(np.float32),
    }
    act_theirs, _ = theirs.policy.predict(theirs.normalization.normalize_obs(obs), deterministic=True)
    act_ours, _ = ours.policy.predict(ours.normalization.normalize_obs(new_obs), deterministic=True)
    np.testing.assert_allclose(act_ours, act_theirs, atol=1e-5)
    env.close()


def test_init_partial_on_the_same_task_keeps_the_value_function_and_acts_as_before(tmp_path):
    source, run = tmp_path / "eye", tmp_path / "fine"
    train(_tiny("pointing", PerceptionSettings(target=True)), source)
    finer = PerceptionSettings(target=True, target_fine_scale_m=0.015)
    train(_tiny("pointing", finer, total_steps=0, init_from=str(source), init_partial=True), run)
    theirs, ours = load_user(str(source)), load_user(str(run))
    mine, original = ours.policy.policy.state_dict(), theirs.policy.policy.state_dict()
    for name in ("value_net.weight", "mlp_extractor.value_net.0.weight", "action_net.weight"):
        assert torch.equal(mine[name], original[name]), name
    np.testing.assert_array_equal(ours.normalization.ret_rms.var, theirs.normalization.ret_rms.var)
    env = make_env(ours.config)
    obs, _ = env.reset(seed=4)
    assert obs["target"].shape == (7,)
    old_obs = {**obs, "target": obs["target"][:4]}
    act_theirs, _ = theirs.policy.predict(theirs.normalization.normalize_obs(old_obs), deterministic=True)
    act_ours, _ = ours.policy.predict(ours.normalization.normalize_obs(obs), deterministic=True)
    np.testing.assert_allclose(act_ours, act_theirs, atol=1e-5)
    env.close()


def test_init_partial_needs_init_from():
    with pytest.raises(ConfigError, match=r"init_partial needs training\.init_from"):
        _tiny("pointing", PerceptionSettings(), init_partial=True)


def test_init_from_refuses_a_user_with_other_spaces_or_another_network(tmp_path):
    source = tmp_path / "source"
    train(tiny_config(total_steps=ROLLOUT), source)
    base = tiny_config()
    training = dataclasses.replace(base.training, total_steps=0, init_from=str(source))
    with pytest.raises(ConfigError, match="observation space"):
        train(dataclasses.replace(base, training=training, perception=PerceptionSettings(tactile=True)), tmp_path / "a")
    with pytest.raises(ConfigError, match="does not match this run's ppo settings"):
        ppo = dataclasses.replace(base.ppo, net_arch=(16, 16))
        train(dataclasses.replace(base, training=training, ppo=ppo), tmp_path / "b")
    with pytest.raises(ConfigError, match="no run folder or shipped user"):
        train(dataclasses.replace(base, training=dataclasses.replace(training, init_from="nobody")), tmp_path / "c")


def test_the_exploration_ceiling_falls_with_the_steps_and_caps_every_actions_noise(tmp_path):
    config = dataclasses.replace(
        tiny_config(), ppo=dataclasses.replace(tiny_config().ppo, log_std_init=0.0, log_std_ceiling=(-0.5, -2.5))
    )
    result = train(config, tmp_path)
    lines = [json.loads(line) for line in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    # Applied at each rollout's start: -0.5 at step 0, then 2.0 lower over the 512 steps, by the step count.
    total = config.training.total_steps
    assert [line["log_std_ceiling"] for line in lines] == pytest.approx(
        [-0.5 - 2.0 * (line["step"] - ROLLOUT) / total for line in lines]
    )
    # SB3 started the noise at log std 0; the first rollout already sampled under the ceiling.
    assert all(line["log_std_mean"] <= line["log_std_ceiling"] + 0.05 for line in lines)
    final = PPO.load(result.policy, device="cpu")
    last_ceiling = -0.5 - 2.0 * (result.steps_done - ROLLOUT) / total
    assert float(final.policy.log_std.detach().max()) <= last_ceiling + 0.05


def test_start_postures_come_back_towards_rest_with_the_steps(tmp_path):
    base = tiny_config()
    posture = StartPostureSettings(share=1.0, elbow_flexion_deg=(60.0, 120.0), toward_rest=(0.0, 0.8))
    config = dataclasses.replace(base, training=dataclasses.replace(base.training, start_posture=posture))
    train(config, tmp_path)
    lines = [json.loads(line) for line in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    # Set at each rollout's start, by the step count: 0 at step 0, 0.8 of the way at the run's end.
    total = config.training.total_steps
    assert [line["start_toward_rest"] for line in lines] == pytest.approx(
        [0.8 * (line["step"] - ROLLOUT) / total for line in lines]
    )
    plain = tmp_path / "plain"
    train(tiny_config(total_steps=ROLLOUT), plain)
    assert "start_toward_rest" not in json.loads((plain / "metrics.jsonl").read_text().splitlines()[0])
    with pytest.raises(ValueError, match=r"toward_rest takes \[start, end\]"):
        StartPostureSettings(toward_rest=(0.5,))


def test_a_run_from_a_trained_user_may_restart_its_noise_and_keeps_everything_else(tmp_path):
    source = tmp_path / "source"
    train(dataclasses.replace(tiny_config(total_steps=ROLLOUT), ppo=dataclasses.replace(tiny_config().ppo,
          log_std_init=-3.0)), source)  # fmt: skip
    base = tiny_config()
    config = dataclasses.replace(
        base,
        ppo=dataclasses.replace(base.ppo, log_std_init=-3.0, log_std_restart=-1.25),
        training=dataclasses.replace(base.training, total_steps=0, init_from=str(source)),
    )
    train(config, tmp_path / "restarted")
    trained, restarted = (PPO.load(folder / "policy.zip", device="cpu") for folder in (source, tmp_path / "restarted"))
    assert float(trained.policy.log_std.detach().max()) < -2.5
    assert torch.equal(restarted.policy.log_std.detach(), torch.full_like(restarted.policy.log_std, -1.25))
    for name, weights in trained.policy.state_dict().items():
        if name != "log_std":
            assert torch.equal(weights, restarted.policy.state_dict()[name]), name
    with pytest.raises(ConfigError, match=r"log_std_restart restarts the noise of a trained start"):
        dataclasses.replace(base, ppo=dataclasses.replace(base.ppo, log_std_restart=-1.0))


def test_the_exploration_ceiling_takes_two_numbers():
    with pytest.raises(ConfigError, match=r"ppo.log_std_ceiling takes \[start, final\]"):
        PPOSettings(log_std_ceiling=(-1.0,))


def _saturated_model(config: RunConfig, tmp_path):
    """A model whose every mean action starts at 1.5, ten noise deviations beyond the bound the env clips to."""
    env = _wrap(make_vec_env(config, threads=1), config)
    model = make_model(config, env, tmp_path)
    with torch.no_grad():
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.fill_(1.5)
    return model


def _mean_excess(model: PPO, obs: dict) -> float:
    """How far the mean actions lie beyond where relative control (eq. 2) clips them, on average."""
    means = mean_action(model, obs).numpy()
    raw = model.get_vec_normalize_env().unnormalize_obs(obs)
    activation = (raw["proprioception"][:, 15:41] + 1) / 2  # after 5 angles, 5 velocities, 5 accelerations
    high, low = np.minimum(1.0, 1.0 - activation), np.maximum(-1.0, -activation)
    return float((np.maximum(means - high, 0.0) + np.maximum(low - means, 0.0)).mean())


def test_the_bound_loss_brings_saturated_mean_actions_back_inside_the_action_space(tmp_path):
    ppo = dataclasses.replace(
        tiny_config().ppo, batch_size=32, log_std_init=-3.0, learning_rate=3e-3, learning_rate_final=3e-3
    )
    plain = dataclasses.replace(tiny_config(total_steps=16 * ROLLOUT), ppo=ppo)
    bounded = dataclasses.replace(plain, ppo=dataclasses.replace(ppo, bound_mean_actions=True))
    excess = {}
    for name, config in (("plain", plain), ("bounded", bounded)):
        model = _saturated_model(config, tmp_path / name)
        assert isinstance(model, BoundedPPO) == (name == "bounded")
        model.learn(config.training.total_steps)
        # On the states of its last rollout (flattened by the update: one a row), which the pass acted on.
        excess[name] = _mean_excess(model, dict(model.rollout_buffer.observations))
    # Every muscle went fully on and stays so whatever the noise: PPO alone leaves the means where they
    # were (1.5, the clip at 0 once a muscle is fully on), the pass after each update pulls them in.
    assert excess["plain"] > 1.0
    assert excess["bounded"] < 0.3, excess
    assert model.beyond_bound < 0.9


def test_a_bounded_run_logs_its_share_beyond_the_bound_and_resumes_bounded(tmp_path):
    config = tiny_config(total_steps=3 * ROLLOUT)
    config = dataclasses.replace(config, ppo=dataclasses.replace(config.ppo, bound_mean_actions=True))
    stop = threading.Event()
    train(config, tmp_path, hooks=[lambda p: stop.set() if p.steps_done >= 2 * ROLLOUT else None], stop=stop)
    _, path = latest_checkpoint(tmp_path)
    assert list(BoundedPPO.load(path, device="cpu").activation_columns) == [15, 41]
    result = train(config, tmp_path, resume=True)
    lines = [json.loads(line) for line in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    # The share is measured in the update that follows a rollout, so the first line has none.
    assert "mean_actions_beyond_bound" not in lines[0]
    assert all(0.0 <= line["mean_actions_beyond_bound"] <= 1.0 for line in lines[1:])
    assert list(PPO.load(result.policy, device="cpu").activation_columns) == [15, 41]


def test_the_bound_of_a_mean_action_is_where_relative_control_clips_the_excitation(tmp_path):
    config = dataclasses.replace(tiny_config(), ppo=dataclasses.replace(tiny_config().ppo, bound_mean_actions=True))
    model = make_model(config, _wrap(make_vec_env(config, threads=1), config), tmp_path)
    proprioception = np.zeros((2, 44), dtype=np.float32)
    proprioception[0, 15:41] = -1.0  # every muscle at rest (activations are observed as 2a - 1)
    proprioception[1, 15:41] = 0.5  # every muscle at 0.75
    model.get_vec_normalize_env().training = False
    spaces_ = model.observation_space.spaces
    raw = {key: np.zeros((2, *space.shape), dtype=np.float32) for key, space in spaces_.items()}
    obs = model.get_vec_normalize_env().normalize_obs({**raw, "proprioception": proprioception})
    low, high = model.action_bounds({key: torch.as_tensor(value) for key, value in obs.items()})
    # At rest any action below 0 excites nothing and up to 1 excites fully; at 0.75, -0.75 and +0.25.
    assert low.numpy() == pytest.approx(np.repeat([[0.0], [-0.75]], 26, axis=1), abs=1e-4)
    assert high.numpy() == pytest.approx(np.repeat([[1.0], [0.25]], 26, axis=1), abs=1e-4)
    absolute = dataclasses.replace(config, control=dataclasses.replace(config.control, mode="absolute"))
    model = make_model(absolute, _wrap(make_vec_env(absolute, threads=1), absolute), tmp_path)
    assert model.activation_columns is None
    assert [float(bound) for bound in model.action_bounds(obs)] == [-1.0, 1.0]


def test_a_value_warmup_moves_only_the_value_function_then_everything(tmp_path):
    source = tmp_path / "source"
    train(tiny_config(total_steps=ROLLOUT), source)
    base = tiny_config(total_steps=3 * ROLLOUT)
    config = dataclasses.replace(
        base,
        ppo=dataclasses.replace(base.ppo, value_warmup_steps=2 * ROLLOUT),
        training=dataclasses.replace(base.training, init_from=str(source)),
    )
    train(config, tmp_path / "warm")
    start = PPO.load(source / "policy.zip", device="cpu").policy.state_dict()

    def changed(folder) -> set[str]:
        weights = PPO.load(folder, device="cpu").policy.state_dict()
        return {name for name, value in weights.items() if not torch.equal(value, start[name])}

    value_only = {"mlp_extractor.value_net", "value_net"}
    after_warmup = changed(tmp_path / "warm" / "checkpoints" / f"step_{2 * ROLLOUT}.zip")
    assert after_warmup and all(name.startswith(tuple(value_only)) for name in after_warmup)
    assert any(not name.startswith(tuple(value_only)) for name in changed(tmp_path / "warm" / "policy.zip"))
    lines = [json.loads(line) for line in (tmp_path / "warm" / "metrics.jsonl").read_text().splitlines()]
    assert [line.get("value_only", False) for line in lines] == [True, True, False]
