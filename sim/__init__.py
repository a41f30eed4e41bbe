"""simuser's simulated user: a muscle-driven arm with perception, doing interactive tasks in MuJoCo.

Importing ``sim`` registers one Gymnasium environment per task (``sim/Pointing-v0``, ...).
"""

import gymnasium

from sim.tasks import TASKS

for _name, _entry in TASKS.items():
    if _entry.env_id not in gymnasium.registry:
        gymnasium.register(id=_entry.env_id, entry_point="sim.env:SimUserEnv", kwargs={"task": _name})
