"""What every task's figures share: how they are saved (an .svg and a .png each), and the histogram of hit
trials' movement times that the report draws for a table that has them."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

# Files only: no display, and the same output on every machine.
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.figure import Figure

FIGURE_DPI = 150
"""Resolution of the .png files."""

MOVEMENT_TIME_PLOT = "movement_time"
"""Name of the movement-time histogram."""

HISTOGRAM_BINS = 20
"""Bins of the movement-time histogram (fewer when there are fewer hit trials)."""


def plot_movement_time(movement_times_s: Sequence[float], out_dir: Path, name: str = MOVEMENT_TIME_PLOT) -> list[Path]:
    """Histogram of the hit trials' movement times, as ``movement_time.svg`` and ``.png``."""
    fig, ax = plt.subplots(figsize=(6, 4))
    if movement_times_s:
        ax.hist(movement_times_s, bins=min(HISTOGRAM_BINS, max(len(movement_times_s), 1)), color="tab:blue")
    else:
        ax.text(0.5, 0.5, "no hit trials", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("Movement time MT [s]")
    ax.set_ylabel("Hit trials")
    ax.set_title(f"Movement-time distribution, {len(movement_times_s)} hit trials")
    return save_figure(fig, out_dir, name)


def save_figure(fig: Figure, out_dir: Path, name: str) -> list[Path]:
    """Write ``name``.svg and ``name``.png into ``out_dir`` and free the figure."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / f"{name}.svg", out_dir / f"{name}.png"]
    fig.tight_layout()
    for path in paths:
        fig.savefig(path, dpi=FIGURE_DPI)
    plt.close(fig)
    return paths
