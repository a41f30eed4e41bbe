"""simuser's web backend: REST API, auth, database, migrations and artifact storage.

Nothing here imports MuJoCo or torch: uploaded devices are validated by ``python -m sim.devices`` in a child
process.
"""
