"""The report of a design study, ``report.html`` (self-contained) and ``report.pdf``, and its trials as one table.

Both show the conditions with their figures and confidence intervals, the comparisons (metric, A, B, B − A with
its CI, Holm-corrected p, effect size and a sentence) and the Fitts slopes compared, then the plots: a forest
plot of the differences (``differences``), each condition's Fitts plot (``fitts_by_condition``) and, when the
conditions form a grid of numeric parameters, heatmaps over its first two axes or, with one axis, lines
(``grid``). The plots are saved under ``plots/`` as ``.svg`` and ``.png``, as an evaluation's are.
"""

from __future__ import annotations

import html
import math
import textwrap
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, NamedTuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.backends.backend_pdf import PdfPages

from sim.analysis import shannon_id_bits
from sim.files import write_atomic
from sim.plots import save_figure
from sim.report import TEXT_WRAP_CHARS, html_document, image_page, inline_svg, text_pages
from sim.results import PLOTS, REPORT_HTML, REPORT_PDF, TRIALS, TRIALS_PARQUET
from sim.studies.statistics import (
    COMPARED_METRICS,
    EFFORT,
    MOVEMENT_TIME,
    SHOULDER_LOAD,
    SUCCESS,
    THROUGHPUT,
    TRIAL_TIME,
    ConditionData,
    Metric,
    format_amount,
    format_number,
)

DIFFERENCES_PLOT = "differences"
FITTS_PLOT = "fitts_by_condition"
GRID_PLOT = "grid"
PANELS_PER_ROW = 3
"""Fitts panels side by side."""
PANEL_SIZE_IN = (4.0, 3.2)
TRIAL_ALPHA = 0.3
"""Opacity of the hit trials in the Fitts panels, so the line stays visible through them."""
GRID_METRICS = (
    (MOVEMENT_TIME, "Mean movement time [ms]"),
    (SUCCESS, "Success rate [%]"),
    (EFFORT, "Effort per trial"),
    (SHOULDER_LOAD, "Shoulder load [N·m]"),
)
"""The grid's panels: what each shows, and its title."""
VALUE_BOX = {"boxstyle": "round", "facecolor": "white", "alpha": 0.7, "linewidth": 0}
"""Behind a heatmap cell's value, so that it reads on any colour."""
PANEL_ROW_HEIGHT_IN = 0.35
"""Height of one comparison in the forest plot."""


class _Column(NamedTuple):
    """A column of the conditions' table: a metric's mean with its CI."""

    key: str
    heading: str
    scale: float
    unit: str
    number_format: str


CONDITION_COLUMNS = (
    _Column(SUCCESS.key, "Success", 100.0, "%", ".1f"),
    _Column(MOVEMENT_TIME.key, "Movement time", MOVEMENT_TIME.scale, MOVEMENT_TIME.unit, ".0f"),
    _Column(TRIAL_TIME.key, "Trial time", TRIAL_TIME.scale, TRIAL_TIME.unit, ".0f"),
    _Column(THROUGHPUT, "Throughput", 1.0, "bits/s", ".2f"),
    _Column(EFFORT.key, "Effort per trial", 1.0, "", EFFORT.number_format),
    _Column(SHOULDER_LOAD.key, "Shoulder load", 1.0, SHOULDER_LOAD.unit, SHOULDER_LOAD.number_format),
)
CONDITION_HEADINGS = ["Condition", "Parameters", "Episodes", "Trials", *(c.heading for c in CONDITION_COLUMNS), "Fitts"]
COMPARISON_HEADINGS = ["Metric", "A", "B", "B − A [CI]", "p (Holm)", "Effect size", "In words"]
SLOPE_HEADINGS = ["A", "B", "Slope A", "Slope B", "B − A [CI]", "p (Holm)", "In words"]


def write_study_report(study_dir: Path, analysis: dict[str, Any], conditions: list[ConditionData]) -> tuple[Path, Path]:
    """Draw the plots into ``study_dir/plots`` and write ``report.html`` and ``report.pdf``; return their paths.

    ``analysis`` is what `sim.studies.statistics.analyse` returned for ``conditions``.
    """
    plot_dir = study_dir / PLOTS
    plots = [plot_differences(analysis, plot_dir), plot_fitts_by_condition(analysis, conditions, plot_dir)]
    if analysis.get("grid"):
        plots.append(plot_grid(analysis["grid"], plot_dir))
    svgs = [path for paths in plots for path in paths if path.suffix == ".svg"]
    pngs = [path for paths in plots for path in paths if path.suffix == ".png"]
    html_path, pdf_path = study_dir / REPORT_HTML, study_dir / REPORT_PDF
    document = _html(analysis, svgs)
    write_atomic(html_path, lambda tmp: tmp.write_text(document, encoding="utf-8"))
    write_atomic(pdf_path, lambda tmp: _write_pdf(tmp, analysis, pngs))
    return html_path, pdf_path


def write_tidy_trials(study_dir: Path, conditions: Sequence[ConditionData]) -> tuple[Path, Path]:
    """All trials of all conditions as ``trials.csv`` and ``trials.parquet``; return their paths."""
    table = tidy_trials(conditions)
    study_dir.mkdir(parents=True, exist_ok=True)
    csv_path, parquet_path = study_dir / TRIALS, study_dir / TRIALS_PARQUET
    write_atomic(csv_path, lambda tmp: table.to_csv(tmp, index=False))
    write_atomic(parquet_path, lambda tmp: table.to_parquet(tmp, engine="pyarrow", index=False))
    return csv_path, parquet_path


def tidy_trials(conditions: Sequence[ConditionData]) -> pd.DataFrame:
    """One row per trial: ``condition`` first, then a column per parameter key, then the trials' own columns.

    A parameter whose values are all numbers is a float column (NaN where a condition lacks it), any other a
    string column, so that Parquet gets one type per column.
    """
    keys = list(dict.fromkeys(key for condition in conditions for key in condition.parameters))
    trial_columns = {column for condition in conditions for column in condition.trials.columns}
    clashing = sorted({"condition", *trial_columns} & set(keys))
    if clashing:
        raise ValueError(f"parameter keys {', '.join(clashing)} clash with the trial table's columns")
    numeric = {
        key: all(
            isinstance(value, int | float) and not isinstance(value, bool)
            for condition in conditions
            if (value := condition.parameters.get(key)) is not None
        )
        for key in keys
    }
    frames = []
    for condition in conditions:
        columns: dict[str, Any] = {"condition": condition.name}
        for key in keys:
            value = condition.parameters.get(key)
            if numeric[key]:
                columns[key] = math.nan if value is None else float(value)
            else:
                columns[key] = None if value is None else str(value)
        frames.append(condition.trials.assign(**columns)[[*columns, *condition.trials.columns]])
    return pd.concat(frames, ignore_index=True)


def plot_differences(analysis: dict[str, Any], out_dir: Path, name: str = DIFFERENCES_PLOT) -> list[Path]:
    """A forest plot: per metric, each comparison's B − A with its CI, and the line of no difference."""
    metrics = [m for m in COMPARED_METRICS if any(m.key in c["metrics"] for c in analysis["comparisons"])]
    panel_height_in = 1.0 + PANEL_ROW_HEIGHT_IN * len(analysis["comparisons"])
    fig, axes = plt.subplots(max(len(metrics), 1), 1, figsize=(7, 0.6 + panel_height_in * max(len(metrics), 1)))
    for ax, metric in zip(np.atleast_1d(axes), metrics, strict=False):
        rows = [(c, c["metrics"][metric.key]) for c in analysis["comparisons"] if metric.key in c["metrics"]]
        for row, (_, entry) in enumerate(rows):
            if entry.get("difference") is None:
                continue
            difference = entry["difference"] * metric.scale
            if entry["ci_low"] is not None and entry["ci_high"] is not None:
                ax.plot([entry["ci_low"] * metric.scale, entry["ci_high"] * metric.scale], [row, row], color="tab:blue")
            ax.plot(
                difference, row, "o", color="tab:blue", markerfacecolor="tab:blue" if entry["significant"] else "white"
            )
        ax.axvline(0.0, color="grey", linestyle=":", linewidth=1)
        ax.set_yticks(range(len(rows)), [f"{c['b']} − {c['a']}" for c, _ in rows])
        ax.set_ylim(len(rows) - 0.5, -0.5)
        ax.set_xlabel(f"Difference in {metric.label}" + (f" [{metric.unit}]" if metric.unit else ""))
    first = np.atleast_1d(axes)[0]
    if not metrics:
        _say(first, "no comparisons: the study has one condition")
    first.set_title(f"B − A with {_percent(analysis['confidence_level'])} CIs (filled: significant after Holm)")
    return save_figure(fig, out_dir, name)


def plot_fitts_by_condition(
    analysis: dict[str, Any], conditions: Sequence[ConditionData], out_dir: Path, name: str = FITTS_PLOT
) -> list[Path]:
    """One panel per condition: movement time against ID of its hit trials, and its Fitts line."""
    columns = min(len(conditions), PANELS_PER_ROW)
    rows = math.ceil(len(conditions) / columns)
    fig, axes = plt.subplots(
        rows, columns, figsize=(PANEL_SIZE_IN[0] * columns, PANEL_SIZE_IN[1] * rows), sharex=True, sharey=True,
        squeeze=False,
    )  # fmt: skip
    for ax, condition in zip(axes.flat, conditions, strict=False):
        hits = condition.trials[condition.trials["hit"].astype(bool)]
        id_bits = shannon_id_bits(hits["distance_m"], hits["width_m"])
        ax.scatter(id_bits, hits["movement_time_s"], s=6, color="grey", alpha=TRIAL_ALPHA)
        fit = analysis["conditions"][condition.name]["fitts"]
        if "error" in fit:
            _say(ax, fit["error"])
        else:
            line_id = np.array([id_bits.min(), id_bits.max()])
            ax.plot(line_id, fit["a_s"] + fit["b_s_per_bit"] * line_id, color="tab:red")
            r_squared = "—" if fit["r_squared"] is None else f"{fit['r_squared']:.3f}"
            ax.set_title(f"{condition.name}\nb = {1000 * fit['b_s_per_bit']:.0f} ms/bit, R² = {r_squared}", fontsize=9)
    for ax in axes.flat[len(conditions) :]:
        ax.set_axis_off()
    for ax in axes[-1]:
        ax.set_xlabel("ID = log₂(D/W + 1) [bits]")
    for ax in axes[:, 0]:
        ax.set_ylabel("Movement time [s]")
    return save_figure(fig, out_dir, name)


def plot_grid(grid: dict[str, Any], out_dir: Path, name: str = GRID_PLOT) -> list[Path]:
    """Each grid metric over the first two parameter axes as a heatmap, or over the one axis as a line.

    When more than two parameters vary, a cell shows the mean over the conditions that share its first two.
    """
    shown = [(metric, title) for metric, title in GRID_METRICS if any(metric.key in c["means"] for c in grid["cells"])]
    axes_keys = list(grid["axes"])[:2]
    fig, axes = plt.subplots(1, len(shown), figsize=(4.2 * len(shown), 3.8), squeeze=False)
    for ax, (metric, title) in zip(axes[0], shown, strict=True):
        # Success is shown in %, not percentage points: these are levels, not differences.
        values = _grid_values(grid, axes_keys, metric.key) * metric.scale
        x_values = grid["axes"][axes_keys[0]]
        if len(axes_keys) == 1:
            ax.plot(x_values, values[0], "o-")
            ax.set_ylabel(title)
        else:
            image = ax.imshow(values, origin="lower", aspect="auto", cmap="viridis")
            fig.colorbar(image, ax=ax)
            ax.set_yticks(range(len(grid["axes"][axes_keys[1]])), [f"{v:g}" for v in grid["axes"][axes_keys[1]]])
            ax.set_xticks(range(len(x_values)), [f"{v:g}" for v in x_values])
            ax.set_ylabel(axes_keys[1])
            for (row, column), value in np.ndenumerate(values):
                if np.isfinite(value):
                    ax.text(column, row, f"{value:{metric.number_format}}", ha="center", va="center", bbox=VALUE_BOX)
            ax.set_title(title)
        ax.set_xlabel(axes_keys[0])
    if len(grid["axes"]) > 2:
        fig.suptitle(f"Means over {', '.join(list(grid['axes'])[2:])} where conditions share a cell")
    return save_figure(fig, out_dir, name)


def _grid_values(grid: dict[str, Any], axes_keys: list[str], metric_key: str) -> np.ndarray:
    """The metric's means on the grid of ``axes_keys``, rows the second axis (one row with one axis), NaN if none."""
    x_axis = grid["axes"][axes_keys[0]]
    y_axis = grid["axes"][axes_keys[1]] if len(axes_keys) > 1 else [None]
    sums, counts = np.zeros((len(y_axis), len(x_axis))), np.zeros((len(y_axis), len(x_axis)))
    for cell in grid["cells"]:
        value = cell["means"].get(metric_key)
        if value is None:
            continue
        row = y_axis.index(cell["coordinates"][axes_keys[1]]) if len(axes_keys) > 1 else 0
        column = x_axis.index(cell["coordinates"][axes_keys[0]])
        sums[row, column] += value
        counts[row, column] += 1
    with np.errstate(invalid="ignore"):
        return sums / counts


def _say(ax: Axes, text: str) -> None:
    ax.text(0.5, 0.5, "\n".join(textwrap.wrap(text, 40)), ha="center", va="center", transform=ax.transAxes)


def _percent(level: float) -> str:
    return f"{100 * level:g} %"


def _with_interval(
    mean: float | None,
    low: float | None,
    high: float | None,
    scale: float,
    unit: str,
    number_format: str,
    signed: bool = False,
) -> str:
    """``mean unit [low, high]``, each times ``scale``; a dash without a mean."""
    if mean is None:
        return "—"
    text = format_amount(mean * scale, unit, number_format, signed)
    if low is None or high is None:
        return text
    return f"{text} [{format_number(low * scale, number_format)}, {format_number(high * scale, number_format)}]"


def _p_value(p: float | None) -> str:
    return "—" if p is None else ("< 0.001" if p < 0.001 else f"{p:.3f}")


def _effect_size(metric: Metric, entry: dict[str, Any]) -> str:
    if entry.get("effect_size") is None:
        return "—"
    if metric.binary:
        return f"Δ = {format_number(100 * entry['effect_size'], '.1f', signed=True)} pp"
    return f"d_z = {format_number(entry['effect_size'], '.2f')}"


def _parameters(parameters: dict[str, Any]) -> str:
    return ", ".join(f"{key} = {value}" for key, value in parameters.items()) or "—"


def _method(analysis: dict[str, Any]) -> str:
    bootstrap = analysis["bootstrap"]
    baseline = f" Each condition is compared with {analysis['baseline']}." if analysis["baseline"] else ""
    return (
        f"Means with {_percent(analysis['confidence_level'])} {bootstrap['method']} bootstrap CIs that resample "
        f"{bootstrap['resampled']} ({bootstrap['resamples']} resamples, seed {bootstrap['seed']}). Comparisons "
        "match trials by episode and trial index: paired t-tests (Wilcoxon alongside) and exact McNemar tests for "
        f"success, Holm-corrected across the comparisons of each metric, α = {analysis['alpha']:g}. The tests take "
        "matched trials as independent; trials of one episode are correlated, so where a test and its CI disagree, "
        f"trust the CI.{baseline}"
    )


def _condition_rows(analysis: dict[str, Any]) -> list[list[str]]:
    rows = []
    for name, figures in analysis["conditions"].items():
        metrics, fitts = figures["metrics"], figures["fitts"]
        if "error" in fitts:
            fitts_text = fitts["error"]
        else:
            r_squared = "—" if fitts["r_squared"] is None else f"{fitts['r_squared']:.3f}"
            fitts_text = f"a = {fitts['a_s']:.3f} s, b = {fitts['b_s_per_bit']:.3f} s/bit, R² = {r_squared}"
        cells = []
        for column in CONDITION_COLUMNS:
            figure = metrics.get(column.key, {})
            interval = (figure.get("mean"), figure.get("ci_low"), figure.get("ci_high"))
            cells.append(
                figure.get("error") or _with_interval(*interval, column.scale, column.unit, column.number_format)
            )
        rows.append([name, _parameters(figures["parameters"]), str(figures["episodes"]), str(figures["trials"]), *cells,
                     fitts_text])  # fmt: skip
    return rows


def _comparison_rows(analysis: dict[str, Any]) -> list[list[str]]:
    rows = []
    for comparison in analysis["comparisons"]:
        for metric in COMPARED_METRICS:
            entry = comparison["metrics"].get(metric.key)
            if entry is None:
                continue
            difference = (entry["difference"], entry["ci_low"], entry["ci_high"])
            rows.append([
                metric.label, comparison["a"], comparison["b"],
                _with_interval(*difference, metric.scale, metric.unit, metric.number_format, signed=True),
                _p_value(entry["p_holm"]), _effect_size(metric, entry), entry["sentence"],
            ])  # fmt: skip
    return rows


def _slope_rows(analysis: dict[str, Any]) -> list[list[str]]:
    rows = []
    for slope in analysis["fitts_slopes"]:
        if "error" in slope:
            rows.append([slope["a"], slope["b"], "—", "—", "—", "—", slope["sentence"]])
            continue
        difference = (slope["difference_s_per_bit"], slope["ci_low"], slope["ci_high"])
        rows.append([
            slope["a"], slope["b"], format_amount(1000 * slope["slope_a_s_per_bit"], "ms/bit", ".0f"),
            format_amount(1000 * slope["slope_b_s_per_bit"], "ms/bit", ".0f"),
            _with_interval(*difference, 1000.0, "ms/bit", ".0f", signed=True), _p_value(slope["p_holm"]),
            slope["sentence"],
        ])  # fmt: skip
    return rows


def _html_table(headings: list[str], rows: list[list[str]]) -> str:
    escape = html.escape
    head = "".join(f"<th>{escape(heading)}</th>" for heading in headings)
    body = "\n".join("<tr>" + "".join(f"<td>{escape(cell)}</td>" for cell in row) + "</tr>" for row in rows)
    return f"<table>\n<tr>{head}</tr>\n{body}\n</table>"


def _html(analysis: dict[str, Any], plot_svgs: list[Path]) -> str:
    escape = html.escape
    title = escape(f"Design study of {len(analysis['conditions'])} conditions")
    plots = "\n".join(
        f"<figure><figcaption>{escape(path.stem)}</figcaption>{inline_svg(path)}</figure>" for path in plot_svgs
    )
    return html_document(
        title,
        f"""<h1>{title}</h1>
<p>{escape(_method(analysis))}</p>
<h2>Conditions</h2>
{_html_table(CONDITION_HEADINGS, _condition_rows(analysis))}
<h2>Comparisons</h2>
{_html_table(COMPARISON_HEADINGS, _comparison_rows(analysis))}
<h2>Fitts slopes</h2>
{_html_table(SLOPE_HEADINGS, _slope_rows(analysis))}
<h2>Plots</h2>
{plots}
""",
    )


def _wrapped(text: str, indent: str = "") -> list[str]:
    return textwrap.wrap(text, TEXT_WRAP_CHARS, initial_indent=indent, subsequent_indent=indent) or [""]


def _write_pdf(tmp: Path, analysis: dict[str, Any], plot_pngs: list[Path]) -> None:
    lines = [*_wrapped(_method(analysis)), "", "CONDITIONS", ""]
    for row in _condition_rows(analysis):
        lines += _wrapped(f"{row[0]} ({row[1]}): {row[2]} episodes, {row[3]} trials")
        lines += [
            line
            for heading, cell in zip(CONDITION_HEADINGS[4:], row[4:], strict=True)
            for line in _wrapped(f"{heading}: {cell}", "    ")
        ]
    lines += ["", "COMPARISONS", ""]
    lines += [line for row in _comparison_rows(analysis) for line in [*_wrapped(row[-1]), ""]]
    lines += ["FITTS SLOPES", ""]
    lines += [line for row in _slope_rows(analysis) for line in [*_wrapped(row[-1]), ""]]
    with PdfPages(tmp) as pdf:
        text_pages(pdf, f"Design study of {len(analysis['conditions'])} conditions", lines)
        for png in plot_pngs:
            image_page(pdf, png.stem, png)
        info = pdf.infodict()
        info["Title"] = "simuser design study"
        info["CreationDate"] = datetime.now(UTC)
