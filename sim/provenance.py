"""Where a trained user comes from: ``provenance.json`` beside its policy.

Every run that ``simuser train`` makes gets one (:func:`write_run_provenance`): the config files it was
read from, the start user and its checksum, the commit of the code, steps and wall time.

Every shipped user (``sim/users/<name>/``) has one too. Its stages (config file and metrics log, in
training order), notes and the evaluation figures the documentation reports are written by hand; the
rest is derived from the files and git by :func:`shipped_provenance` (``simuser provenance --write``):
each stage's resolved config, start user, steps and wall time (from its metrics log), the checksums of
the user's files and the commit that shipped its policy. :func:`check_shipped` (``simuser provenance``)
tells what no longer matches.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
from pathlib import Path
from typing import Any

from sim.config import (
    RunConfig,
    config_chain,
    effective_mapping,
    flatten_mapping,
    load_config,
    mapping_differences,
    parse_start,
)
from sim.start_user import CHECKOUT, git_output, sha256_file

PROVENANCE = "provenance.json"
CHECKSUMMED = ("policy.zip", "vecnormalize.pkl", "config.toml")
"""The files of a shipped user whose checksums its provenance records."""


def _shown(path: Path, repository: Path = CHECKOUT) -> str:
    """``path`` from the repository's root when it lies inside, else absolute."""
    resolved = path.resolve()
    return str(resolved.relative_to(repository)) if resolved.is_relative_to(repository) else str(resolved)


def current_commit(repository: Path = CHECKOUT) -> dict[str, Any] | None:
    """The checked-out commit and whether files differ from it; ``None`` outside a git checkout."""
    try:
        commit = subprocess.run(
            ["git", "-C", str(repository), "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
        status = subprocess.run(
            ["git", "-C", str(repository), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    except (FileNotFoundError, subprocess.CalledProcessError):
        return None
    return {"commit": commit, "modified": bool(status.strip())}


def _write_json(path: Path, record: dict[str, Any]) -> None:
    path.write_text(json.dumps(record, indent=2, ensure_ascii=False) + "\n")


# -- runs ------------------------------------------------------------------------------------
def write_run_provenance(
    run_dir: Path, config_file: Path, steps: int, wall_time_s: float, start: Path | None
) -> dict[str, Any]:
    """Record (or, for a resumed run, extend) the provenance of the run in ``run_dir``: one session per
    ``simuser train`` call with its commit, steps and wall time."""
    path = run_dir / PROVENANCE
    record = json.loads(path.read_text()) if path.exists() else {}
    config = load_config(config_file)
    if "start_user" not in record:
        record["config_files"] = [
            {"file": _shown(file), "sha256": sha256_file(file)} for file, _ in config_chain(config_file)
        ]
        record["config_sha256"] = sha256_file(run_dir / "config.toml")
        record["start_user"] = _start_record(config, start)
        distillation = load_config(run_dir / "config.toml").distillation
        if distillation is not None:
            record["teacher"] = {"teacher": distillation.teacher, "folder": _shown(start) if start else None}
    sessions = [*record.get("sessions", []), {**(current_commit() or {}), "steps": steps, "wall_time_s": wall_time_s}]
    record["sessions"] = sessions
    record["steps"] = steps
    record["wall_time_s"] = round(sum(session["wall_time_s"] for session in sessions), 1)
    _write_json(path, record)
    return record


def _start_record(config: RunConfig, start: Path | None) -> dict[str, Any] | None:
    if not config.training.init_from:
        return None
    policy = start / "policy.zip" if start is not None else None
    return {
        "init_from": config.training.init_from,
        "folder": _shown(start) if start is not None else None,
        "policy_sha256": sha256_file(policy) if policy is not None and policy.is_file() else None,
    }


# -- shipped users ---------------------------------------------------------------------------
def metrics_summary(path: Path) -> dict[str, Any]:
    """Steps and training wall time of a metrics log: the sum of each rollout's steps over its steps/s
    (pauses between a stop and a resume do not count)."""
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    seconds, previous = 0.0, 0
    for row in rows:
        seconds += (row["step"] - previous) / row["steps_per_s"]
        previous = row["step"]
    return {
        "steps": rows[-1]["step"],
        "wall_time_s": round(seconds, 1),
        "steps_per_s": round(rows[-1]["step"] / seconds, 1),
    }


def shipped_provenance(folder: Path, repository: Path = CHECKOUT, use_git: bool = True) -> dict[str, Any]:
    """The provenance of the shipped user in ``folder``: the hand-written parts of its ``provenance.json``
    with everything else derived anew (from git too, unless ``use_git`` is false: then the recorded
    commit and start checksums are kept)."""
    recorded = json.loads((folder / PROVENANCE).read_text())
    stages = []
    for number, declared in enumerate(recorded["stages"], start=1):
        config_file = repository / declared["config"]
        config = load_config(config_file)
        stage = {key: declared[key] for key in ("config", "metrics", "trained_config", "note") if key in declared}
        stage["extends"] = [_shown(file, repository) for file, _ in config_chain(config_file)[:-1]]
        stage |= metrics_summary(folder / declared["metrics"])
        stage["metrics_sha256"] = sha256_file(folder / declared["metrics"])
        stage["start"] = _stage_start(config, declared, repository, use_git)
        stage["resolved_config"] = effective_mapping(config)
        stages.append(stage)
        if number > 1 and stage["start"] == {"init_from": None, "policy_sha256": None}:
            raise ValueError(f"{declared['config']} is stage {number} of {folder.name} but starts from scratch")
    derived: dict[str, Any] = {
        "user": folder.name,
        "stages": stages,
        "steps": sum(stage["steps"] for stage in stages),
        "wall_time_s": round(sum(stage["wall_time_s"] for stage in stages), 1),
        "sha256": {name: sha256_file(folder / name) for name in CHECKSUMMED},
        "shipped_in": _shipped_in(folder, repository) if use_git else recorded.get("shipped_in"),
        "evaluation": recorded.get("evaluation", {}),
    }
    return derived


def _stage_start(config: RunConfig, declared: dict[str, Any], repository: Path, use_git: bool) -> dict[str, Any]:
    """The stage's start user (for a distilled user, its teacher) and the checksum of its policy, where one is
    known: pinned, or read from git (without git, the recorded one)."""
    init_from = config.training.init_from
    teacher = config.distillation.teacher if config.distillation is not None else ""
    if not init_from and not teacher:
        return {"init_from": None, "policy_sha256": None}
    start = {"init_from": init_from} if init_from else {"teacher": teacher}
    reference = parse_start(init_from or teacher)
    sha256 = reference.sha256 or None
    if reference.commit and not sha256:
        if use_git:
            policy = git_output(repository, "show", f"{reference.commit}:{reference.source}/policy.zip")
            sha256 = hashlib.sha256(policy).hexdigest()
        else:
            sha256 = declared.get("start", {}).get("policy_sha256")
    return {**start, "policy_sha256": sha256}


def _shipped_in(folder: Path, repository: Path) -> dict[str, str] | None:
    policy = folder / "policy.zip"
    line = git_output(repository, "log", "-1", "--format=%H%x09%cs%x09%s", "--", _shown(policy, repository)).decode()
    if not line.strip():
        return None
    commit, date, subject = line.strip().split("\t", 2)
    return {"commit": commit, "date": date, "subject": subject}


def write_shipped(folder: Path, repository: Path = CHECKOUT) -> None:
    """Rewrite ``folder``'s ``provenance.json`` with everything derived anew."""
    _write_json(folder / PROVENANCE, shipped_provenance(folder, repository))


def _changed_keys(recorded: dict[str, Any], current: dict[str, Any]) -> list[str]:
    """The recorded keys whose value now differs or that are gone. A key added since (a new field, whose
    default keeps the old behaviour) is no change."""
    kept = set(flatten_mapping(recorded))
    return [line for line in mapping_differences(recorded, current) if line.split(":", 1)[0] in kept]


def check_shipped(folder: Path, repository: Path = CHECKOUT) -> list[str]:
    """What in ``folder``'s ``provenance.json`` no longer matches its files and configs (empty: all does)."""
    path = folder / PROVENANCE
    if not path.is_file():
        return [f"{folder.name}: no {PROVENANCE}"]
    recorded = json.loads(path.read_text())
    try:
        derived = shipped_provenance(folder, repository, use_git=False)
    except (OSError, ValueError, KeyError) as error:
        return [f"{folder.name}: {error}"]
    problems = [
        f"{folder.name}: {name} has sha256 {derived['sha256'][name]}, {PROVENANCE} records {theirs}"
        for name, theirs in recorded.get("sha256", {}).items()
        if derived["sha256"].get(name) != theirs
    ]
    for ours, theirs in zip(derived["stages"], recorded["stages"], strict=True):
        where = f"{folder.name}: stage {ours['config']}"
        if ours["metrics_sha256"] != theirs.get("metrics_sha256"):
            problems.append(f"{where}: {ours['metrics']} has changed")
        changed = _changed_keys(theirs.get("resolved_config") or {}, ours["resolved_config"])
        if changed:
            problems.append(f"{where} resolves to another config than recorded (was -> now): " + "; ".join(changed))
        for key in ("extends", "steps", "wall_time_s", "start"):
            if ours[key] != theirs.get(key):
                problems.append(f"{where}: {key} is {ours[key]!r}, {PROVENANCE} records {theirs.get(key)!r}")
    return problems
