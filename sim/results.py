"""The files of an evaluation's folder, by name: what :func:`sim.evaluation.evaluate` writes and the replay
viewer, the worker and the API read (``core.job_files`` restates them for the API, which never imports
``sim``; a test keeps the two equal)."""

TRIALS = "trials.csv"
TRAJECTORIES = "trajectories.npz"
MODEL = "model.mjb"
"""The compiled scene, for replay."""
SUMMARY = "summary.json"
PLOTS = "plots"
"""The folder of the figures, each as ``<name>.svg`` and ``<name>.png``."""
REPORT_HTML = "report.html"
REPORT_PDF = "report.pdf"
