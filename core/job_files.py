"""Where a job's files lie in the artifact store: ``<artifacts>/jobs/<job id>/{run,results}``."""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from pathlib import Path

#: What an evaluation writes, by name: `sim.results`'s names, restated because core never imports sim (a test
#: keeps them equal).
SUMMARY = "summary.json"
TRIALS = "trials.csv"
TRAJECTORIES = "trajectories.npz"
MODEL = "model.mjb"
PLOTS = "plots"
REPORT_HTML = "report.html"
REPORT_PDF = "report.pdf"


@dataclass(frozen=True)
class JobFiles:
    """The folders of one job: a training's run folder, an evaluation's results."""

    root: Path

    @classmethod
    def of(cls, artifacts_dir: Path, job_id: str) -> JobFiles:
        """The files of ``job_id``, which must be a canonical UUID (it becomes a folder name)."""
        if str(uuid.UUID(job_id)) != job_id:
            raise ValueError(f"not a job id: {job_id!r}")
        return cls(artifacts_dir / "jobs" / job_id)

    @property
    def run_dir(self) -> Path:
        """`sim.training.train`'s run folder: config, checkpoints, metrics, final policy."""
        return self.root / "run"

    @property
    def results_dir(self) -> Path:
        """`sim.evaluation.evaluate`'s output folder."""
        return self.root / "results"

    def result(self, name: str) -> Path:
        """One file of the results (``SUMMARY``, ``TRIALS``, ``TRAJECTORIES``, ``MODEL``, ``REPORT_HTML``, ...)."""
        return self.results_dir / name

    def plot_names(self) -> list[str]:
        """The SVG plots the evaluation drew, by name without suffix."""
        folder = self.results_dir / PLOTS
        return sorted(path.stem for path in folder.glob("*.svg")) if folder.is_dir() else []

    def plot(self, name: str) -> Path:
        """The SVG plot ``name``; it must be one of `plot_names` (checked by the caller)."""
        return self.results_dir / PLOTS / f"{name}.svg"
