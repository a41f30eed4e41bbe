"""Where the tasks' folders are and their Gymnasium ids, found without importing them so that ``import sim``
stays light (no MuJoCo).

A task is a subpackage of ``sim.tasks`` or of a package named in :data:`TASK_PACKAGES`; its name is its
folder's name, and its id is derived from that name (:func:`env_id`).
"""

import importlib.util
import os
import pkgutil

import gymnasium

BUILTIN_TASKS = "sim.tasks"
"""The package whose subpackages are the shipped tasks."""
TASK_PACKAGES = "SIMUSER_TASK_PACKAGES"
"""Environment variable naming further packages, comma-separated, whose subpackages are task folders
(plugins, tests); they must be importable."""


def task_packages() -> list[str]:
    """``sim.tasks``, then the packages :data:`TASK_PACKAGES` names."""
    extra = os.environ.get(TASK_PACKAGES, "").split(",")
    return [BUILTIN_TASKS, *(name.strip() for name in extra if name.strip())]


def task_modules() -> dict[str, str]:
    """Task name -> the package of its folder, e.g. ``"pointing" -> "sim.tasks.pointing"``, by name."""
    found: dict[str, str] = {}
    for package in task_packages():
        spec = importlib.util.find_spec(package)
        if spec is None or spec.submodule_search_locations is None:
            raise ValueError(f"{TASK_PACKAGES} names {package!r}, which is no importable package")
        for module in pkgutil.iter_modules(spec.submodule_search_locations):
            if not module.ispkg:
                continue
            if module.name in found:
                raise ValueError(f"task {module.name!r} is declared twice: in {found[module.name]} and in {package}")
            found[module.name] = f"{package}.{module.name}"
    return dict(sorted(found.items()))


def env_id(task: str) -> str:
    """The Gymnasium id of ``task``: its name in CamelCase, e.g. ``sim/RemoteDriving-v0`` for ``remote_driving``."""
    return f"sim/{''.join(part.capitalize() for part in task.split('_'))}-v0"


def register_envs() -> None:
    for task in task_modules():
        if env_id(task) not in gymnasium.registry:
            gymnasium.register(id=env_id(task), entry_point="sim.env:SimUserEnv", kwargs={"task": task})
