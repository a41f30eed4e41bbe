"""The user a training starts from: the folder ``training.init_from`` names, checked against its pin.

A shipped user changes whenever it is retrained, so a config that is a record names its start in a way
that does not move (:func:`sim.config.parse_start`):

- ``<shipped user or run folder>@sha256:<hex>``: that user, whose ``policy.zip`` must have this checksum;
- ``git:<commit>:<folder>``: the user folder as the commit holds it, copied out of this checkout's git
  history into a cache folder (a retired shipped user: ``git:<commit>:sim/users/pointing``);
- ``run:<config file>``: the run that config trains, for a stage that no commit holds; the caller passes
  the run folder, whose ``config.toml`` must resolve to that config.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
from functools import partial
from pathlib import Path

from sim.config import ConfigError, config_differences, load_config, parse_start
from sim.files import write_atomic

CHECKOUT = Path(__file__).resolve().parents[1]
"""The repository this code runs from: ``git:`` references name its history, ``run:`` references its files."""

USER_FILES = ("config.toml", "vecnormalize.pkl", "policy.zip")
"""What a start user needs, in the order they are copied out of git (the policy last: it marks a whole copy)."""


def sha256_file(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def cache_dir() -> Path:
    """Where users copied out of git are kept (``$XDG_CACHE_HOME/simuser``, else ``~/.cache/simuser``)."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "simuser"


def git_output(repository: Path, *args: str) -> bytes:
    """What ``git -C repository <args>`` prints; a failure is a one-line :class:`ConfigError`."""
    try:
        done = subprocess.run(["git", "-C", str(repository), *args], capture_output=True, check=False)
    except FileNotFoundError:
        raise ConfigError("git is not installed; it is needed to read users from the history") from None
    if done.returncode != 0:
        reason = done.stderr.decode(errors="replace").strip().splitlines()
        raise ConfigError(f"git {' '.join(args)} failed in {repository}: {reason[0] if reason else 'no reason given'}")
    return done.stdout


def committed_user(commit: str, folder: str, repository: Path = CHECKOUT) -> Path:
    """The user ``folder`` as ``commit`` holds it, copied out of ``repository``'s history once."""
    target = cache_dir() / "git" / commit / folder
    if (target / "policy.zip").is_file():
        return target
    names = set(git_output(repository, "ls-tree", "--name-only", f"{commit}:{folder}").decode().split())
    if "policy.zip" not in names:
        raise ConfigError(f"{commit}:{folder} holds no policy.zip")
    target.mkdir(parents=True, exist_ok=True)
    for name in USER_FILES:
        if name in names:
            data = git_output(repository, "show", f"{commit}:{folder}/{name}")
            write_atomic(target / name, partial(Path.write_bytes, data=data))
    return target


def _named_user(source: str) -> Path | None:
    from sim.user import SHIPPED_USERS  # here: sim.user loads stable-baselines3, and only this lookup needs it

    for folder in (Path(source), SHIPPED_USERS / source):
        if folder.is_dir():
            return folder
    return None


def resolve_start_user(init_from: str, folder: Path | None = None, repository: Path = CHECKOUT) -> Path | None:
    """The folder of the user ``init_from`` names, its pin checked.

    ``folder`` is where the caller found the user (the platform resolves its own references; a ``run:``
    reference needs the run's folder). ``None`` when an unpinned name matches no folder: loading it says why.
    """
    reference = parse_start(init_from)
    where = f"training.init_from = {init_from!r}"
    if reference.of_run:
        if folder is None:
            raise ConfigError(
                f"{where} starts from the run of that config, which no commit holds: train it, then pass "
                "its run folder (simuser train --init-folder RUN)"
            )
        _check_run_of(folder, repository / reference.source, where)
    elif reference.commit and folder is None:
        folder = committed_user(reference.commit, reference.source, repository)
    elif folder is None:
        folder = _named_user(reference.source)
    if reference.sha256:
        policy = folder / "policy.zip" if folder is not None else None
        if policy is None or not policy.is_file():
            raise ConfigError(f"{where}: there is no such user's policy.zip to check the pinned checksum against")
        actual = sha256_file(policy)
        if actual != reference.sha256:
            raise ConfigError(
                f"{where}: its policy.zip has sha256 {actual}, the config pins {reference.sha256} (the user "
                "has changed since; the pinned one is in the git history: git:<commit>:<folder>@sha256:...)"
            )
    return folder


def _check_run_of(folder: Path, config_file: Path, where: str) -> None:
    if not (folder / "config.toml").is_file():
        raise ConfigError(f"{where}: {folder} holds no run (no config.toml)")
    differences = config_differences(load_config(config_file), load_config(folder / "config.toml"))
    if differences:
        raise ConfigError(
            f"{where}: {folder} is not a run of {config_file.name} (that config -> the run's): "
            + "; ".join(differences[:3])
        )
