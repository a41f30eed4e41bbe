import dataclasses
import json
import types
import typing

import pytest

from sim.bounds import field_range
from sim.config import (
    ConfigError,
    CurriculumPoint,
    PerceptionSettings,
    PPOSettings,
    RunConfig,
    StartPostureSettings,
    TrainingSettings,
    dump_config,
    from_mapping,
    load_config,
)
from sim.control import ControlConfig
from sim.perception import VisionConfig
from sim.tasks import TASKS, task_entry
from sim.tasks.pointing import PointingConfig
from sim.training import Curriculum
from tests.sim.helpers import REPOSITORY, RUN_CONFIGS


def write(tmp_path, text):
    path = tmp_path / "run.toml"
    path.write_text(text)
    return path


def test_defaults_and_values_from_toml(tmp_path):
    config = load_config(
        write(
            tmp_path,
            """
task = "pointing"
action_rate_hz = 20
[task_params]
dwell_time_s = 0.3
[perception.vision]
channels = ["depth"]
history_s = 0.1
[ppo]
n_envs = 4
net_arch = [64, 64]
[training]
total_steps = 1000
""",
        )
    )
    assert config.action_rate_hz == 20.0 and isinstance(config.action_rate_hz, float)
    assert config.task_config() == PointingConfig(dwell_time_s=0.3)
    assert config.perception.vision is not None and config.perception.vision.history_s == 0.1
    assert config.ppo.n_envs == 4 and config.ppo.net_arch == (64, 64) and config.ppo.n_steps == 128
    assert config.training.total_steps == 1000


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[ppo]\nn_env = 3", r"unknown key\(s\) \['n_env'\] in \[ppo\]; valid keys: n_envs"),
        ("colour = 1", r"unknown key\(s\) \['colour'\] in the top level"),
        (
            "[task_params]\nradius = 0.1",
            r"unknown key\(s\) \['radius'\] in \[task_params\]; valid: .*target_radius_max_m",
        ),
        ("[ppo]\nn_envs = '3'", "ppo.n_envs must be an integer"),
        ("[control]\nmode = 'torque'", "control.mode must be a string \\(one of 'relative', 'absolute'\\)"),
        (
            "task = 'typing'",
            "unknown task 'typing'; valid tasks: choice_reaction, device, pointing, remote_driving, tracking",
        ),
        ("[perception.vision]\nchannels = ['x']", "vision channels must be"),
        ("[ppo]\nbatch_size = 100000", "batch_size must not exceed"),
        ("[[curriculum]]\nstep = 0\n[curriculum.task_params]\nsize = 1", r"unknown task parameter\(s\) \['size'\]"),
        ("x = ", "is not valid TOML"),
        (
            "[training.start_posture]\nelbow_flexion_deg = [90, 10]",
            r"start_posture.elbow_flexion_deg takes two angles, the lower first, not \[90.0, 10.0\]",
        ),
        ("[training.start_posture]\nshare = 1.5", "share"),
    ],
)
def test_bad_configs_are_rejected_with_a_clear_message(tmp_path, text, message):
    with pytest.raises(ConfigError, match=message):
        load_config(write(tmp_path, text))


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "nope.toml")


def test_resolved_config_reads_back_equal(tmp_path):
    config = RunConfig(
        task_params={"targets_per_episode": 5},
        curriculum=(
            CurriculumPoint(0, {"target_radius_min_m": 0.15}),
            CurriculumPoint(100, {"target_radius_min_m": 0.05}),
        ),
    )
    assert load_config(write(tmp_path, dump_config(config))) == config


@pytest.mark.parametrize("path", RUN_CONFIGS, ids=lambda path: str(path.relative_to(REPOSITORY)))
def test_every_config_makes_a_valid_task_at_every_curriculum_point(path):
    config = load_config(path)
    task_config = task_entry(config.task).config_class
    curriculum = Curriculum(config.curriculum)
    for step in [0, *(point.step for point in config.curriculum), config.training.total_steps]:
        params = {**config.task_params, **curriculum.params_at(step)}
        made = task_config(**params)  # raises on an unknown field or a value out of range
        for name, value in params.items():
            assert getattr(made, name) == (tuple(value) if isinstance(value, list) else value), (path.name, step, name)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[ppo]\nlearning_rate = nan", r"^ppo\.learning_rate must be a finite number, not nan$"),
        ("action_rate_hz = inf", r"^action_rate_hz must be a finite number, not inf$"),
        ("[control]\neffort_weight = -inf", r"^control\.effort_weight must be a finite number, not -inf$"),
        ("[task_params]\ndwell_time_s = nan", r"^\[task_params\]: dwell_time_s must be a finite number, not nan$"),
        (
            "[[curriculum]]\nstep = 0\n[curriculum.task_params]\nplane_depth_m = inf",
            r"^\[task_params\]: plane_depth_m must be a finite number, not inf$",
        ),
        (
            "[task_params]\ndevice_position_m = [0.5, nan, 0.0]",
            r"^\[task_params\]: device_position_m must be a finite number, not nan$",
        ),
    ],
)
def test_nan_and_infinity_are_refused_with_the_key(tmp_path, text, message):
    with pytest.raises(ConfigError, match=message):
        load_config(write(tmp_path, text))


def test_nan_in_json_is_refused_too():
    # The API hands the worker JSON, whose parser reads NaN and Infinity.
    with pytest.raises(ConfigError, match=r"^ppo\.gamma must be a finite number, not nan$"):
        from_mapping(RunConfig, json.loads('{"ppo": {"gamma": NaN}}'))
    with pytest.raises(ConfigError, match=r"trial_timeout_s must be a finite number, not inf"):
        from_mapping(RunConfig, json.loads('{"task_params": {"trial_timeout_s": Infinity}}'))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("action_rate_hz = 600", r"^\[top level\]: action_rate_hz = 600\.0 is outside its allowed range \(0, 500\]$"),
        ("action_rate_hz = 0", r"action_rate_hz = 0\.0 is outside its allowed range \(0, 500\]"),
        ("[ppo]\nn_envs = 1000", r"^\[ppo\]: n_envs = 1000 is outside its allowed range \[1, 256\]$"),
        ("[ppo]\nn_envs = 0", r"n_envs = 0 is outside its allowed range \[1, 256\]"),
        ("[ppo]\nlearning_rate = 0", r"learning_rate = 0\.0 is outside its allowed range \(0, 1\]"),
        ("[ppo]\ngamma = 1.5", r"gamma = 1\.5 is outside its allowed range \(0, 1\]"),
        ("[ppo]\ngae_lambda = 0", r"gae_lambda = 0\.0 is outside its allowed range \(0, 1\]"),
        ("[ppo]\nnet_arch = [64, 0]", r"net_arch = 0 is outside its allowed range \[1, 4096\]"),
        ("[ppo]\ntarget_kl = -0.1", r"target_kl = -0\.1 is outside its allowed range \(0, 10\]"),
        (
            "[training]\ntotal_steps = 2_000_000_000",
            r"^\[training\]: total_steps = 2000000000 is outside its allowed range \[0, 1000000000\]$",
        ),
        ("[training]\nseed = -1", r"seed = -1 is outside its allowed range \[0, 4294967295\]"),
        (
            "[training]\ntotal_steps = 10_000_000\ncheckpoint_every_steps = 5000",
            r"checkpoint_every_steps = 5000 would write more than 1000 checkpoints in 10000000 steps; "
            r"set it to at least 10000",
        ),
        (
            "[control]\nmotor_noise_level = 3",
            r"^\[control\]: motor_noise_level = 3\.0 is outside its allowed range \[0, 1\]$",
        ),
        ("[perception.vision]\nwidth_px = 0", r"width_px = 0 is outside its allowed range \[1, 1024\]"),
        ("[perception.vision]\nhistory_s = 0", r"history_s = 0\.0 is outside its allowed range \(0, 5\]"),
        (
            "[[curriculum]]\nstep = -5",
            r"^\[curriculum\[0\]\]: step = -5 is outside its allowed range \[0, 1000000000\]$",
        ),
        (
            "[task_params]\ndwell_time_s = 20",
            r"^\[task_params\]: dwell_time_s = 20 is outside its allowed range \(0, 10\]$",
        ),
        ("[task_params]\ntargets_per_episode = 0", r"targets_per_episode = 0 is outside its allowed range \[1, 1000\]"),
        (
            "[task_params]\ndevice_position_m = [0.5, 0, 5]",
            r"device_position_m = 5 is outside its allowed range \[-2, 2\]",
        ),
        ("[task_params]\ndwell_time_s = 'long'", r"dwell_time_s must be a number, not 'long'"),
        (
            "[[curriculum]]\nstep = 0\n[curriculum.task_params]\ntrial_timeout_s = 100",
            r"trial_timeout_s = 100 is outside its allowed range \(0, 60\]",
        ),
        ("task = 'tracking'\n[task_params]\nf_max_hz = 50", r"f_max_hz = 50 is outside its allowed range \[0, 10\]"),
        (
            "task = 'remote_driving'\n[task_params]\ncar_mass_kg = 0",
            r"car_mass_kg = 0 is outside its allowed range \(0, 1000\]",
        ),
        (
            "task = 'choice_reaction'\n[task_params]\nstimuli_per_episode = 5000",
            r"stimuli_per_episode = 5000 is outside its allowed range \[1, 1000\]",
        ),
    ],
)
def test_numbers_out_of_range_are_refused_with_the_key_value_and_range(tmp_path, text, message):
    with pytest.raises(ConfigError, match=message):
        load_config(write(tmp_path, text))


def test_the_edges_of_the_ranges_are_allowed(tmp_path):
    config = load_config(
        write(
            tmp_path,
            """
action_rate_hz = 500
[ppo]
n_envs = 256
gamma = 1
learning_rate_final = 0
[training]
total_steps = 1_000_000
checkpoint_every_steps = 1000
""",
        )
    )
    assert (config.action_rate_hz, config.ppo.n_envs, config.ppo.gamma) == (500.0, 256, 1.0)
    assert config.training.checkpoint_every_steps == 1000


def _numeric(annotation) -> bool:
    """Whether a field of this type holds numbers (alone, optional, or in a tuple)."""
    if annotation in (int, float):
        return True
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType, tuple):
        return any(_numeric(arg) for arg in args if arg not in (type(None), Ellipsis))
    return False


CONFIG_CLASSES = [
    RunConfig, PerceptionSettings, VisionConfig, ControlConfig, PPOSettings, TrainingSettings, StartPostureSettings,
    CurriculumPoint,
    *(entry.config_class for entry in TASKS.values()),
]  # fmt: skip


@pytest.mark.parametrize("cls", CONFIG_CLASSES, ids=lambda cls: cls.__name__)
def test_every_numeric_field_declares_a_range_that_holds_its_default(cls):
    hints = typing.get_type_hints(cls)
    numeric = [field for field in dataclasses.fields(cls) if _numeric(hints[field.name])]
    unbounded = [field.name for field in numeric if field_range(field) is None]
    assert not unbounded, f"{cls.__name__} has numeric fields without a range: {unbounded}"
    for field in numeric:
        default = field.default
        if default is dataclasses.MISSING or default is None:
            continue
        allowed = field_range(field)
        assert all(item in allowed for item in (default if isinstance(default, tuple) else (default,))), field.name
