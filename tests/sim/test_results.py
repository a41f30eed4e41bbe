"""The evaluation's result files as a contract: their names, and what each task's trials.csv and summary.json hold."""

from __future__ import annotations

from core import job_files
from sim import results


def test_core_names_the_result_files_as_sim_does() -> None:
    # core restates sim's names because the API never imports sim; this keeps the two from drifting apart.
    names = ("SUMMARY", "TRIALS", "TRAJECTORIES", "MODEL", "PLOTS", "REPORT_HTML", "REPORT_PDF")
    assert {name: getattr(job_files, name) for name in names} == {name: getattr(results, name) for name in names}
