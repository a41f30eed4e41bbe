"""Figure of the choice-reaction evaluation."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from sim.plots import save_figure
from sim.tasks.choice_reaction.task import BUTTON_COLOURS

HISTOGRAM_BINS = 20
"""Bins of the reaction-time histogram (fewer when there are fewer correct presses)."""


def plot_reaction_times(rows: list[dict[str, Any]], out_dir: Path, name: str = "reaction_times") -> list[Path]:
    """Histogram of the correct presses' reaction times, stacked by button."""
    fig, ax = plt.subplots(figsize=(6, 4))
    correct = [row for row in rows if row["correct"]]
    if correct:
        times = [
            [row["reaction_time_s"] for row in correct if row["stimulus"] == i] for i in range(len(BUTTON_COLOURS))
        ]
        colours = [rgba[:3] for rgba in BUTTON_COLOURS.values()]
        bins = min(HISTOGRAM_BINS, max(len(correct), 1))
        ax.hist(times, bins=bins, stacked=True, color=colours, label=list(BUTTON_COLOURS))
        ax.legend()
    else:
        ax.text(0.5, 0.5, "no correct presses", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("Reaction time, stimulus to press [s]")
    ax.set_ylabel("Correct presses")
    ax.set_title(f"Choice reaction, {len(correct)} of {len(rows)} stimuli answered correctly")
    return save_figure(fig, out_dir, name)
