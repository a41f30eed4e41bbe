"""The job folder layout the workers write and the API serves."""

from __future__ import annotations

from pathlib import Path

import pytest

from core.job_files import PLOTS, SUMMARY, JobFiles

JOB_ID = "0b7a9c3e-58f4-4a44-9a8e-3f1d2c4b5a69"


def test_a_job_has_a_run_folder_and_results_under_its_id(tmp_path: Path) -> None:
    files = JobFiles.of(tmp_path, JOB_ID)
    assert files.run_dir == tmp_path / "jobs" / JOB_ID / "run"
    assert files.result(SUMMARY) == tmp_path / "jobs" / JOB_ID / "results" / "summary.json"


@pytest.mark.parametrize("job_id", ["../etc", JOB_ID.upper(), JOB_ID.replace("-", ""), ""])
def test_only_a_canonical_uuid_names_a_job_folder(tmp_path: Path, job_id: str) -> None:
    with pytest.raises(ValueError):
        JobFiles.of(tmp_path, job_id)


def test_plots_are_the_svg_files_the_evaluation_drew(tmp_path: Path) -> None:
    files = JobFiles.of(tmp_path, JOB_ID)
    assert files.plot_names() == []
    (files.results_dir / PLOTS).mkdir(parents=True)
    for name in ("fitts.svg", "velocity.svg", "notes.txt"):
        (files.results_dir / PLOTS / name).write_text("")
    assert files.plot_names() == ["fitts", "velocity"]
    assert files.plot("fitts") == files.results_dir / PLOTS / "fitts.svg"
