"""Figure of the tracking evaluation (paper Fig. 7)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sim.evaluation import StepRecorder
from sim.plots import save_figure


def plot_distance(
    recorder: StepRecorder,
    f_max_hz: Sequence[float],
    target_radius_m: float,
    out_dir: Path,
    name: str = "tracking_distance",
) -> list[Path]:
    """Distance to the target centre against time: mean and range of each of ``f_max_hz`` (paper Fig. 7)."""
    keys = ("episode", "time_s", "f_max_hz", "distance_to_centre_m")
    steps = {key: np.asarray(recorder.steps[key]) for key in keys}
    fig, ax = plt.subplots(figsize=(7, 4))
    for f_max in f_max_hz:
        episodes = np.unique(steps["episode"][steps["f_max_hz"] == f_max])
        if not len(episodes):
            continue
        curves = [steps["distance_to_centre_m"][steps["episode"] == e] for e in episodes]
        length = min(len(c) for c in curves)
        stacked = np.array([c[:length] for c in curves])
        time_s = steps["time_s"][steps["episode"] == episodes[0]][:length]
        (line,) = ax.plot(time_s, stacked.mean(axis=0), label=f"f_max = {f_max} Hz (n = {len(episodes)})")
        ax.fill_between(time_s, stacked.min(axis=0), stacked.max(axis=0), color=line.get_color(), alpha=0.2)
    ax.axhline(target_radius_m, color="grey", linestyle="--", linewidth=1, label="target radius")
    ax.set_yscale("log")
    ax.set_xlabel("Time [s]")
    ax.set_ylabel("Fingertip to target centre [m]")
    ax.set_title("Tracking: distance to the target")
    ax.legend()
    return save_figure(fig, out_dir, name)
