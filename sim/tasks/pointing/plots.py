"""Figures of the pointing analysis (paper Figs. 5 and 6); each function writes an .svg and a .png of one figure."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sim.analysis import FittsFit, MinimumJerkComparison, TrialTable, WidthGroupProjection, shannon_id_bits
from sim.plots import save_figure

TRIAL_ALPHA = 0.15
"""Opacity of individual trials behind the group means, faint so the means stay readable."""


def plot_fitts(fit: FittsFit, out_dir: Path, trials: TrialTable | None = None, name: str = "fitts") -> list[Path]:
    """Group means of MT against ID with the fitted line (paper Fig. 5, top); ``trials`` adds the hit trials faintly."""
    fig, ax = plt.subplots(figsize=(6, 4))
    id_range = [fit.group_id_bits.min(), fit.group_id_bits.max()]
    if trials is not None:
        trial_id = shannon_id_bits(trials.distance_m[trials.hit], trials.width_m[trials.hit])
        ax.scatter(trial_id, trials.movement_time_s[trials.hit], s=6, color="grey", alpha=TRIAL_ALPHA, label="trials")
        id_range = [min(id_range[0], trial_id.min()), max(id_range[1], trial_id.max())]
    ax.scatter(fit.group_id_bits, fit.group_mt_s, color="tab:blue", label=f"group means (n = {fit.n_groups})")
    line_id = np.array(id_range)
    sign = "+" if fit.b_s_per_bit >= 0 else "−"
    ax.plot(
        line_id,
        fit.a_s + fit.b_s_per_bit * line_id,
        color="tab:red",
        label=f"MT = {fit.a_s:.3f} s {sign} {abs(fit.b_s_per_bit):.3f} s/bit · ID  (R² = {fit.r_squared:.3f})",
    )
    ax.set_xlabel("Index of difficulty ID = log₂(D/W + 1) [bits]")
    ax.set_ylabel("Movement time MT [s]")
    ax.set_title(f"Fitts' law, {fit.n_trials} hit trials")
    ax.legend()
    return save_figure(fig, out_dir, name)


def plot_projected_by_width(
    groups: Sequence[WidthGroupProjection], out_dir: Path, name: str = "projected_by_width"
) -> list[Path]:
    """Mean projected position and velocity against time, one line per width bin (paper Fig. 5, bottom)."""
    fig, (position_ax, velocity_ax) = plt.subplots(2, 1, sharex=True, figsize=(6, 6))
    for group in groups:
        low_cm, high_cm = group.width_min_m * 100, group.width_max_m * 100
        widths = f"{low_cm:.0f}" if round(low_cm) == round(high_cm) else f"{low_cm:.0f}–{high_cm:.0f}"
        label = f"W = {widths} cm (n = {group.n_trials})"
        position_ax.plot(group.time_s, group.position, label=label)
        velocity_ax.plot(group.time_s, group.velocity_per_s, label=label)
    position_ax.axhline(1.0, color="grey", linestyle=":", linewidth=1)
    position_ax.set_ylabel("Projected position [D] (start 0, target 1)")
    velocity_ax.set_ylabel("Projected velocity [1/s]")
    velocity_ax.set_xlabel("Time since trial start [s]")
    position_ax.set_title("Effect of target width on the mean projected trajectory")
    position_ax.legend()
    return save_figure(fig, out_dir, name)


def plot_min_jerk(comparison: MinimumJerkComparison, out_dir: Path, name: str = "min_jerk") -> list[Path]:
    """A trial's projected position and velocity (solid) next to its minimum-jerk profile (dashed), as in Fig. 6."""
    fig, (position_ax, velocity_ax) = plt.subplots(1, 2, figsize=(9, 3.5))
    position_ax.plot(comparison.time_s, comparison.position, label="simulation")
    position_ax.plot(comparison.time_s, comparison.min_jerk_position, linestyle="--", label="minimum jerk")
    velocity_ax.plot(comparison.time_s, comparison.velocity_per_s, label="simulation")
    velocity_ax.plot(comparison.time_s, comparison.min_jerk_velocity_per_s, linestyle="--", label="minimum jerk")
    position_ax.set_ylabel("Projected position [D]")
    velocity_ax.set_ylabel("Projected velocity [1/s]")
    position_ax.set_title(f"RMSE {comparison.position_rmse:.3f} D")
    velocity_ax.set_title(f"RMSE {comparison.velocity_rmse_per_s:.3f} 1/s")
    for ax in (position_ax, velocity_ax):
        ax.set_xlabel("Time since trial start [s]")
        ax.legend()
    return save_figure(fig, out_dir, name)
