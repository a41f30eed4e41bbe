"""simuser's simulated user: a muscle-driven arm with perception, doing interactive tasks in MuJoCo.

Importing ``sim`` registers one Gymnasium environment per task (``sim/Pointing-v0``, ...); MuJoCo
itself loads only when an environment is made.
"""

from sim.registration import register_envs

register_envs()
