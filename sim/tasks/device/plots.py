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
    """Time to operate of the correct trials against the distance to the element (left) and against Fitts'
    index of difficulty with the fitted line when there is one (right), one colour per element."""
    fig, (by_distance, by_id) = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    correct = [row for row in rows if row["correct"]]
    for element in sorted({row["element"] for row in correct}):
        mine = [row for row in correct if row["element"] == element]
        times = [r["operate_time_s"] for r in mine]
        by_distance.scatter([100 * r["distance_m"] for r in mine], times, s=12, label=element)
        by_id.scatter([r["id_bits"] for r in mine], times, s=12)
    if fitts is not None and correct:
        ids = np.array([row["id_bits"] for row in correct])
        line = np.linspace(ids.min(), ids.max(), 2)
        label = f"a = {fitts['a_s']:.3f} s, b = {fitts['b_s_per_bit']:.3f} s/bit, R² = {fitts['r_squared']:.2f}"
        by_id.plot(line, fitts["a_s"] + fitts["b_s_per_bit"] * line, color="black", label=label)
        by_id.legend(fontsize="small")
    if correct:
        by_distance.legend(fontsize="small", ncol=2)
    else:
        by_distance.text(0.5, 0.5, "no element operated correctly", ha="center", va="center",
                         transform=by_distance.transAxes)  # fmt: skip
    by_distance.set_xlabel("Distance from the fingertip to the element at the trial's start [cm]")
    by_distance.set_ylabel("Time to operate [s]")
    by_id.set_xlabel("Index of difficulty, log2(D / W + 1) [bit]")
    fig.suptitle(f"{len(correct)} of {len(rows)} trials operated correctly")
    return save_figure(fig, out_dir, name)
