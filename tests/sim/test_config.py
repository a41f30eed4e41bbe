import pytest

from sim.config import ConfigError, CurriculumPoint, RunConfig, dump_config, load_config
from sim.tasks import task_entry
from sim.tasks.pointing import PointingConfig
from sim.training import Curriculum
from tests.sim.helpers import CONFIGS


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
        ("task = 'typing'", "unknown task 'typing'; valid tasks: choice_reaction, pointing, remote_driving, tracking"),
        ("[perception.vision]\nchannels = ['x']", "vision channels must be"),
        ("[ppo]\nbatch_size = 100000", "batch_size must not exceed"),
        ("[[curriculum]]\nstep = 0\n[curriculum.task_params]\nsize = 1", r"unknown task parameter\(s\) \['size'\]"),
        ("x = ", "is not valid TOML"),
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


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*.toml")), ids=lambda path: path.stem)
def test_every_config_makes_a_valid_task_at_every_curriculum_point(path):
    config = load_config(path)
    task_config = task_entry(config.task).config_class
    curriculum = Curriculum(config.curriculum)
    for step in [0, *(point.step for point in config.curriculum), config.training.total_steps]:
        params = {**config.task_params, **curriculum.params_at(step)}
        made = task_config(**params)  # raises on an unknown field or a value out of range
        for name, value in params.items():
            assert getattr(made, name) == (tuple(value) if isinstance(value, list) else value), (path.name, step, name)
