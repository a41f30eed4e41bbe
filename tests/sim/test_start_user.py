"""Finding the user a training starts from, and refusing one that is not the pinned one."""

import hashlib
import subprocess

import pytest

from sim.config import ConfigError, RunConfig, TrainingSettings, dump_config, load_config
from sim.start_user import committed_user, resolve_start_user
from sim.training import train


def fake_user(folder, policy=b"policy bytes"):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "policy.zip").write_bytes(policy)
    (folder / "vecnormalize.pkl").write_bytes(b"statistics")
    (folder / "config.toml").write_text(dump_config(RunConfig()))
    return folder


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def test_a_pinned_checksum_must_match_the_users_policy(tmp_path):
    user = fake_user(tmp_path / "user")
    assert resolve_start_user(f"{user}@sha256:{sha256(b'policy bytes')}") == user
    assert resolve_start_user(str(user)) == user
    wrong = "0" * 64
    with pytest.raises(ConfigError) as error:
        resolve_start_user(f"{user}@sha256:{wrong}")
    assert sha256(b"policy bytes") in str(error.value) and wrong in str(error.value)


def test_a_pin_checks_the_folder_the_platform_found_too(tmp_path):
    user = fake_user(tmp_path / "job", policy=b"retrained")
    with pytest.raises(ConfigError, match="has changed since"):
        resolve_start_user(f"pointing@sha256:{sha256(b'first')}", user)
    with pytest.raises(ConfigError, match=r"no such user.s policy\.zip"):
        resolve_start_user(f"nobody@sha256:{sha256(b'first')}")


def test_the_shipped_users_checksums_pin_them(tmp_path):
    from sim.user import SHIPPED_USERS

    policy = (SHIPPED_USERS / "tracking" / "policy.zip").read_bytes()
    assert resolve_start_user(f"tracking@sha256:{sha256(policy)}") == SHIPPED_USERS / "tracking"


@pytest.fixture
def repository(tmp_path, monkeypatch):
    """A git repository whose one commit holds a user folder; the cache of copied users in tmp_path."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    repo = tmp_path / "repo"
    fake_user(repo / "sim" / "users" / "pointing", policy=b"committed policy")
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run(["git", "init", "-q", str(repo)], check=True)
    subprocess.run([*git, "add", "."], check=True)
    subprocess.run([*git, "commit", "-q", "-m", "user"], check=True)
    commit = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    # The folder moves on; the pin keeps naming the committed user.
    (repo / "sim" / "users" / "pointing" / "policy.zip").write_bytes(b"retrained policy")
    return repo, commit


def test_a_git_pin_copies_the_committed_user_out_of_the_history(repository, tmp_path):
    repo, commit = repository
    folder = resolve_start_user(f"git:{commit}:sim/users/pointing", repository=repo)
    assert folder == tmp_path / "cache" / "simuser" / "git" / commit / "sim" / "users" / "pointing"
    assert (folder / "policy.zip").read_bytes() == b"committed policy"
    assert (folder / "vecnormalize.pkl").read_bytes() == b"statistics"
    assert load_config(folder / "config.toml") == RunConfig()
    again = f"git:{commit}:sim/users/pointing@sha256:{sha256(b'committed policy')}"
    assert resolve_start_user(again, repository=repo) == folder  # from the cache, checked again


def test_a_git_pin_that_names_nothing_says_so(repository):
    repo, commit = repository
    with pytest.raises(ConfigError, match="failed in"):
        resolve_start_user(f"git:{'0' * 40}:sim/users/pointing", repository=repo)
    with pytest.raises(ConfigError, match="failed in"):
        committed_user(commit, "sim/users/nobody", repo)
    with pytest.raises(ConfigError, match=r"holds no policy\.zip"):
        committed_user(commit, "sim", repo)


def test_a_run_pin_needs_a_run_of_that_config(tmp_path):
    config_file = tmp_path / "configs" / "stage.toml"
    config_file.parent.mkdir()
    config_file.write_text("[training]\ntotal_steps = 1000\nseed = 3\n")
    reference = "run:configs/stage.toml"
    with pytest.raises(ConfigError, match="--init-folder"):
        resolve_start_user(reference, repository=tmp_path)
    run = fake_user(tmp_path / "runs" / "stage")
    (run / "config.toml").write_text(dump_config(load_config(config_file)))
    assert resolve_start_user(reference, run, repository=tmp_path) == run
    (run / "config.toml").write_text(dump_config(RunConfig(training=TrainingSettings(total_steps=1000, seed=4))))
    with pytest.raises(ConfigError, match=r"is not a run of stage.toml .*training.seed: 3 -> 4"):
        resolve_start_user(reference, run, repository=tmp_path)
    with pytest.raises(ConfigError, match="holds no run"):
        resolve_start_user(reference, tmp_path, repository=tmp_path)


def test_training_refuses_a_changed_start_before_writing_anything(tmp_path):
    user = fake_user(tmp_path / "user", policy=b"retrained")
    config = RunConfig(training=TrainingSettings(total_steps=128, init_from=f"{user}@sha256:{'0' * 64}"))
    with pytest.raises(ConfigError, match="has changed since"):
        train(config, tmp_path / "run")
    assert not (tmp_path / "run" / "config.toml").exists()
