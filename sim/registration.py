"""Gymnasium ids of the tasks, kept free of MuJoCo so that ``import sim`` stays light."""

import gymnasium

#: Task name -> Gymnasium id; ``sim.tasks.TASKS`` holds the same names.
ENV_IDS = {
    "pointing": "sim/Pointing-v0",
    "tracking": "sim/Tracking-v0",
    "remote_driving": "sim/RemoteDriving-v0",
    "choice_reaction": "sim/ChoiceReaction-v0",
}


def register_envs() -> None:
    for task, env_id in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="sim.env:SimUserEnv", kwargs={"task": task})
