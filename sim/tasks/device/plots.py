"""Figure of a device evaluation."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sim.plots import save_figure


def plot_press_times(
    rows: list[dict[str, Any]], fitts: dict[str, Any] | None, out_dir: Path, name: str = "press_times"
) -> list[Path]:
    """Time to operate of the correct trials against Fitts' index of difficulty, one colour per element, with
    the fitted line when there is one."""
    fig, ax = plt.subplots(figsize=(6, 4))
    correct = [row for row in rows if row["correct"]]
    for element in sorted({row["element"] for row in correct}):
        mine = [row for row in correct if row["element"] == element]
        ax.scatter([r["id_bits"] for r in mine], [r["operate_time_s"] for r in mine], s=12, label=element)
    if fitts is not None and correct:
        ids = np.array([row["id_bits"] for row in correct])
        line = np.linspace(ids.min(), ids.max(), 2)
        label = f"a = {fitts['a_s']:.3f} s, b = {fitts['b_s_per_bit']:.3f} s/bit, R² = {fitts['r_squared']:.2f}"
        ax.plot(line, fitts["a_s"] + fitts["b_s_per_bit"] * line, color="black", label=label)
    if correct:
        ax.legend(fontsize="small")
    else:
        ax.text(0.5, 0.5, "no element operated correctly", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("Index of difficulty, log2(D / W + 1) [bit]")
    ax.set_ylabel("Time to operate [s]")
    ax.set_title(f"{len(correct)} of {len(rows)} trials operated correctly")
    return save_figure(fig, out_dir, name)
