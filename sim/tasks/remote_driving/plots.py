"""Figure of the remote-driving evaluation (paper Fig. 8)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sim.evaluation import StepRecorder
from sim.plots import save_figure


def plot_distances(
    log: StepRecorder, box_half_length_m: float, out_dir: Path, name: str = "remote_driving_distances"
) -> list[Path]:
    """Fingertip-to-knob and car-to-box distance against time, mean and range (paper Fig. 8)."""
    episode = np.asarray(log.steps["episode"])
    time_all = np.asarray(log.steps["time_s"])
    fig, ax = plt.subplots(figsize=(7, 4))
    for key, label, colour in (
        ("fingertip_stick_distance_m", "fingertip to stick", "teal"),
        ("car_box_distance_m", "car to box", "tab:red"),
    ):
        values = np.asarray(log.steps[key])
        curves = [values[episode == e] for e in np.unique(episode)]
        length = min(len(c) for c in curves)
        stacked = np.array([c[:length] for c in curves])
        time_s = time_all[episode == episode[0]][:length]
        ax.plot(time_s, stacked.mean(axis=0), color=colour, label=label)
        ax.fill_between(time_s, stacked.min(axis=0), stacked.max(axis=0), color=colour, alpha=0.2)
    ax.axhline(box_half_length_m, color="tab:red", linestyle="--", linewidth=1, label="box half length")
    ax.set_xlabel("Time [s]")
    ax.set_ylabel("Distance [m]")
    ax.set_title(f"Remote driving, {len(np.unique(episode))} episodes")
    ax.legend()
    return save_figure(fig, out_dir, name)
