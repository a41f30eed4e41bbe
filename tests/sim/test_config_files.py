"""Config files with parents (``extend``), the layout of configs/ and experiments/, and pinned starts."""

import subprocess

import pytest

from sim.config import ConfigError, config_chain, load_config, parse_start, restated_keys
from sim.tasks.pointing import PointingConfig
from tests.sim.helpers import CONFIGS, EXPERIMENTS, REPOSITORY, RUN_CONFIGS


def write(folder, name, text):
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


PARENT = """
task = "pointing"
[task_params]
dwell_time_s = 0.3
targets_per_episode = 4
[perception.vision]
history_s = 0.1
[ppo]
n_envs = 8
n_steps = 256
[[curriculum]]
step = 0
[curriculum.task_params]
target_radius_min_m = 0.15
[[curriculum]]
step = 1000
[curriculum.task_params]
target_radius_min_m = 0.05
"""


def test_a_child_overrides_its_parent_key_by_key(tmp_path):
    write(tmp_path, "base/parent.toml", PARENT)
    child = write(
        tmp_path,
        "child.toml",
        """
extend = "base/parent.toml"
action_rate_hz = 100.0
[task_params]
targets_per_episode = 2
[perception.vision]
channels = ["r"]
[ppo]
n_envs = 4
""",
    )
    config = load_config(child)
    assert config.action_rate_hz == 100.0
    # Tables merge key by key, at every depth: what the child leaves out keeps the parent's value.
    assert config.task_config() == PointingConfig(dwell_time_s=0.3, targets_per_episode=2)
    assert config.perception.vision is not None
    assert config.perception.vision.channels == ("r",) and config.perception.vision.history_s == 0.1
    assert config.ppo.n_envs == 4 and config.ppo.n_steps == 256
    assert [point.step for point in config.curriculum] == [0, 1000]


def test_arrays_are_replaced_whole_and_a_table_can_be_switched_off(tmp_path):
    write(tmp_path, "parent.toml", PARENT)
    child = write(
        tmp_path,
        "child.toml",
        """
extend = "parent.toml"
[perception]
vision = false
[[curriculum]]
step = 0
[curriculum.task_params]
targets_per_episode = 1
""",
    )
    config = load_config(child)
    assert config.perception.vision is None
    assert [(point.step, point.task_params) for point in config.curriculum] == [(0, {"targets_per_episode": 1})]
    no_curriculum = write(tmp_path, "none.toml", 'extend = "parent.toml"\ncurriculum = []\n')
    assert load_config(no_curriculum).curriculum == ()


def test_parents_chain_recursively_root_first(tmp_path):
    write(tmp_path, "a.toml", 'task = "tracking"\n[ppo]\nn_envs = 8\n')
    write(tmp_path, "sub/b.toml", 'extend = "../a.toml"\n[ppo]\nn_steps = 64\n')
    c = write(tmp_path, "sub/c.toml", 'extend = "b.toml"\n[ppo]\nn_epochs = 2\n')
    config = load_config(c)
    assert config.task == "tracking" and (config.ppo.n_envs, config.ppo.n_steps, config.ppo.n_epochs) == (8, 64, 2)
    assert [path.name for path, _ in config_chain(c)] == ["a.toml", "b.toml", "c.toml"]


def test_a_cycle_is_refused_naming_the_files(tmp_path):
    write(tmp_path, "a.toml", 'extend = "b.toml"\n')
    write(tmp_path, "b.toml", 'extend = "a.toml"\n')
    with pytest.raises(ConfigError, match=r"extend each other in a cycle: .*a\.toml -> .*b\.toml -> .*a\.toml"):
        load_config(tmp_path / "a.toml")
    write(tmp_path, "self.toml", 'extend = "self.toml"\n')
    with pytest.raises(ConfigError, match="cycle"):
        load_config(tmp_path / "self.toml")


def test_a_missing_parent_is_refused_in_one_readable_line(tmp_path):
    child = write(tmp_path, "child.toml", 'extend = "nope.toml"\n')
    with pytest.raises(ConfigError) as error:
        load_config(child)
    message = str(error.value)
    assert "\n" not in message
    assert "child.toml: extend = 'nope.toml', but there is no config file" in message and "nope.toml" in message


def test_unknown_keys_are_refused_after_merging(tmp_path):
    write(tmp_path, "parent.toml", "[ppo]\nn_env = 3\n")
    child = write(tmp_path, "child.toml", 'extend = "parent.toml"\n[ppo]\nn_steps = 64\n')
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['n_env'\] in \[ppo\]"):
        load_config(child)
    with pytest.raises(ConfigError, match="extend must be a config file's name"):
        load_config(write(tmp_path, "bad.toml", "extend = 3\n"))


def test_restated_keys_are_what_the_parent_or_the_defaults_already_say(tmp_path):
    write(tmp_path, "parent.toml", PARENT)
    child = write(
        tmp_path,
        "child.toml",
        """
extend = "parent.toml"
[task_params]
dwell_time_s = 0.3
trial_timeout_s = 4.0
targets_per_episode = 14
[ppo]
n_envs = 8
n_steps = 128
""",
    )
    # dwell_time_s as the parent sets it, trial_timeout_s as the task's default; the other two differ.
    assert restated_keys(child) == ["task_params.dwell_time_s", "task_params.trial_timeout_s", "ppo.n_envs"]
    root = write(tmp_path, "root.toml", 'task = "pointing"\naction_rate_hz = 20.0\n[perception.vision]\n')
    assert restated_keys(root) == ["action_rate_hz"]


@pytest.mark.parametrize("path", RUN_CONFIGS, ids=lambda path: str(path.relative_to(REPOSITORY)))
def test_no_config_restates_what_its_parent_or_the_defaults_say(path):
    assert restated_keys(path) == [], f"{path.name} sets keys to the values they have without it"


def test_configs_hold_a_few_canonical_configs_per_task():
    names = {path.stem for path in CONFIGS.glob("*.toml")}
    assert {"pointing", "tracking", "choice_reaction", "remote_driving"} <= names
    # Each task's user that sees has its distillation config beside them.
    assert {f"{task}_vision" for task in ("pointing", "tracking", "choice_reaction", "remote_driving")} <= names
    assert len(names) <= 20


@pytest.mark.parametrize("path", sorted(EXPERIMENTS.glob("*/*.toml")), ids=lambda path: path.stem)
def test_experiments_are_records_with_pinned_starts_and_parents(path):
    assert path.parent.name[:4].isdigit(), "experiments lie in a folder per date (YYYY-MM-DD)"
    assert (path.parent / "README.md").is_file(), "each date's folder has its log"
    # A record extends only records: a canonical config in configs/ may change.
    for parent, _ in config_chain(path):
        assert parent.resolve().is_relative_to(EXPERIMENTS.resolve()), parent
    init_from = load_config(path).training.init_from
    assert not init_from or parse_start(init_from).pinned, f"{path.name}: init_from = {init_from!r} may move"


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*.toml")), ids=lambda path: path.stem)
def test_canonical_configs_pin_their_starts_too(path):
    for start in _starts(path):
        assert parse_start(start).pinned, f"{path.name}: {start!r} may move"


def _starts(path):
    """The users a config starts from or learns from (its teacher)."""
    config = load_config(path)
    starts = [config.training.init_from, config.distillation.teacher if config.distillation else ""]
    return [start for start in starts if start]


def _git_pins():
    pins = set()
    for path in RUN_CONFIGS:
        for start in _starts(path):
            reference = parse_start(start)
            if reference.commit:
                pins.add((reference.commit, reference.source))
            if reference.of_run:
                assert (REPOSITORY / reference.source).is_file(), f"{path.name}: no config {reference.source}"
    return sorted(pins)


@pytest.mark.parametrize(("commit", "folder"), _git_pins())
def test_git_pins_name_a_committed_user(commit, folder):
    inside = subprocess.run(["git", "-C", str(REPOSITORY), "cat-file", "-t", commit], capture_output=True, text=True)
    if inside.returncode != 0:
        pytest.skip(f"{commit} is not in this checkout's history (a shallow clone?)")
    found = subprocess.run(
        ["git", "-C", str(REPOSITORY), "cat-file", "-e", f"{commit}:{folder}/policy.zip"], capture_output=True
    )
    assert found.returncode == 0, f"{commit} holds no {folder}/policy.zip"


@pytest.mark.parametrize(
    ("init_from", "message"),
    [
        ("pointing@sha256:abc", "must be followed by the 64 hex digits"),
        ("git:cdf1042:sim/users/pointing", "the commit's 40 hex digits"),
        ("git:" + "a" * 40, "the commit's 40 hex digits"),
        ("run:configs/pointing_near_reach", "the config file"),
    ],
)
def test_malformed_pins_are_refused_when_the_config_loads(tmp_path, init_from, message):
    with pytest.raises(ConfigError, match=message):
        load_config(write(tmp_path, "run.toml", f'[training]\ninit_from = "{init_from}"\n'))


def test_pins_taken_apart():
    sha = "0" * 64
    assert parse_start("tracking").pinned is False
    assert parse_start(f"tracking@sha256:{sha}").source == "tracking" and parse_start(f"x@sha256:{sha}").pinned
    git = parse_start(f"git:{'1' * 40}:sim/users/pointing@sha256:{sha}")
    assert (git.commit, git.source, git.sha256) == ("1" * 40, "sim/users/pointing", sha)
    run = parse_start("run:configs/pointing_near_reach.toml")
    assert run.of_run and run.source == "configs/pointing_near_reach.toml"
