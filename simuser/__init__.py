"""The ``simuser`` command: simulated-user commands from ``sim``, platform commands from ``backend``."""
