"""simuser's web backend: REST API, schemas, auth and services, on the shared `core`.

Nothing here imports MuJoCo or torch: uploaded devices are validated by ``python -m sim.devices`` in a child
process.
"""
