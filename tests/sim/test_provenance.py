"""provenance.json: every shipped user's matches its files, and every run writes one."""

import json
from pathlib import Path

import pytest

from sim import cli
from sim.config import config_chain, dump_config, effective_mapping, load_config
from sim.provenance import PROVENANCE, check_shipped, metrics_summary, shipped_provenance, write_run_provenance
from sim.start_user import sha256_file
from sim.training import TrainResult
from sim.user import SHIPPED_USERS, shipped_users
from tests.sim.helpers import REPOSITORY


@pytest.mark.parametrize("name", shipped_users())
def test_every_shipped_user_has_a_provenance_whose_checksums_match(name):
    folder = SHIPPED_USERS / name
    record = json.loads((folder / PROVENANCE).read_text())
    assert check_shipped(folder) == []
    for file in ("policy.zip", "vecnormalize.pkl", "config.toml"):
        assert record["sha256"][file] == sha256_file(folder / file)
    assert record["stages"] and record["evaluation"]["command"].startswith(f"simuser evaluate {name}")
    assert record["steps"] == sum(stage["steps"] for stage in record["stages"])


def _trains_like(config) -> dict:
    mapping = effective_mapping(config)
    del mapping["training"]["init_from"]  # then a moving name, now a pin
    return mapping


@pytest.mark.parametrize("name", shipped_users())
def test_the_stage_configs_train_as_the_shipped_users_were_trained(name):
    folder = SHIPPED_USERS / name
    stages = json.loads((folder / PROVENANCE).read_text())["stages"]
    recorded = [stage for stage in stages if "trained_config" in stage]
    assert stages[-1] in recorded
    for stage in recorded:
        ours = load_config(REPOSITORY / stage["config"])
        assert _trains_like(ours) == _trains_like(load_config(folder / stage["trained_config"])), stage["config"]


def test_a_changed_file_or_config_is_reported(tmp_path):
    folder = tmp_path / "tracking"
    folder.mkdir()
    for file in (SHIPPED_USERS / "tracking").iterdir():
        (folder / file.name).write_bytes(file.read_bytes())
    assert check_shipped(folder, REPOSITORY) == []
    record = json.loads((folder / PROVENANCE).read_text())
    del record["stages"][0]["resolved_config"]["ppo"]["target_kl"]  # as if the field were added since
    (folder / PROVENANCE).write_text(json.dumps(record))
    assert check_shipped(folder, REPOSITORY) == []
    (folder / "vecnormalize.pkl").write_bytes(b"other")
    record = json.loads((folder / PROVENANCE).read_text())
    record["stages"][0]["resolved_config"]["ppo"]["n_envs"] = 8
    (folder / PROVENANCE).write_text(json.dumps(record))
    problems = check_shipped(folder, REPOSITORY)
    assert any("vecnormalize.pkl has sha256" in problem for problem in problems)
    assert any("ppo.n_envs: 8 -> 16" in problem for problem in problems)


def test_a_later_stage_starts_from_the_one_before_or_learns_from_a_teacher(tmp_path):
    folder = tmp_path / "pointing"
    folder.mkdir()
    (folder / "metrics.jsonl").write_bytes((SHIPPED_USERS / "pointing_vision" / "metrics.jsonl").read_bytes())
    for name in ("policy.zip", "vecnormalize.pkl", "config.toml"):
        (folder / name).write_bytes(b"files")

    def stages(*configs):
        record = {"user": "pointing", "stages": [{"config": config, "metrics": "metrics.jsonl"} for config in configs]}
        (folder / PROVENANCE).write_text(json.dumps(record))
        return shipped_provenance(folder, REPOSITORY, use_git=False)["stages"]

    distilled = stages("configs/pointing_near.toml", "configs/pointing_vision.toml")[1]
    assert distilled["start"]["teacher"].startswith("experiments/2026-12-24/absolute_sharpest@sha256:e891fa51")
    with pytest.raises(ValueError, match=r"configs/pointing_near\.toml is stage 2 of pointing but starts from scratch"):
        stages("configs/pointing_near.toml", "configs/pointing_near.toml")


def test_metrics_give_steps_and_wall_time_without_the_pauses(tmp_path):
    log = tmp_path / "metrics.jsonl"
    rows = [{"step": 1000, "time_s": 0, "steps_per_s": 100.0}, {"step": 3000, "time_s": 900, "steps_per_s": 200.0}]
    log.write_text("".join(json.dumps(row) + "\n" for row in rows))
    assert metrics_summary(log) == {"steps": 3000, "wall_time_s": 20.0, "steps_per_s": 150.0}


def test_a_run_records_its_config_files_start_commit_steps_and_time(tmp_path):
    base = tmp_path / "base.toml"
    base.write_text('task = "pointing"\n[ppo]\nn_envs = 4\n')
    user = tmp_path / "user"
    user.mkdir()
    (user / "policy.zip").write_bytes(b"policy")
    child = tmp_path / "child.toml"
    child.write_text(f'extend = "base.toml"\n[training]\ninit_from = "{user}"\n')
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.toml").write_text(dump_config(load_config(child)))
    record = write_run_provenance(run, child, 2048, 10.5, user)
    assert [entry["file"] for entry in record["config_files"]] == [str(base), str(child)]
    assert record["config_files"][1]["sha256"] == sha256_file(child)
    assert record["config_sha256"] == sha256_file(run / "config.toml")
    assert record["start_user"] == {
        "init_from": str(user),
        "folder": str(user),
        "policy_sha256": sha256_file(user / "policy.zip"),
    }
    assert record["steps"] == 2048 and record["wall_time_s"] == 10.5
    assert len(record["sessions"][0].get("commit", "0" * 40)) == 40
    resumed = write_run_provenance(run, child, 4096, 5.0, None)
    assert resumed["start_user"] == record["start_user"] and resumed["steps"] == 4096
    assert resumed["wall_time_s"] == 15.5 and len(resumed["sessions"]) == 2
    assert json.loads((run / PROVENANCE).read_text()) == resumed


def test_simuser_train_writes_the_provenance_and_passes_the_start_on(tmp_path, monkeypatch):
    import sim.training

    config = REPOSITORY / "configs" / "choice_reaction_target.toml"
    calls = {}

    def fake_train(config_, run_dir: Path, **kwargs):
        calls.update(kwargs)
        run_dir.mkdir(parents=True)
        (run_dir / "config.toml").write_text(dump_config(config_))
        return TrainResult(steps_done=128, stopped=False, wall_time_s=1.0, policy=None)

    monkeypatch.setattr(sim.training, "train", fake_train)
    assert cli.main(["train", str(config), "--out", str(tmp_path / "run")]) == 0
    assert calls["init_folder"] == SHIPPED_USERS / "tracking"
    record = json.loads((tmp_path / "run" / PROVENANCE).read_text())
    assert [entry["file"] for entry in record["config_files"]] == [
        str(path.relative_to(REPOSITORY)) for path, _ in config_chain(config)
    ]
    assert record["start_user"]["policy_sha256"] == sha256_file(SHIPPED_USERS / "tracking" / "policy.zip")


def test_simuser_train_refuses_a_run_pin_without_its_folder(tmp_path, capsys):
    config = REPOSITORY / "configs" / "remote_driving_target_continue.toml"
    assert cli.main(["train", str(config), "--out", str(tmp_path / "run")]) == 1
    assert "--init-folder" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
