"""The report of an evaluation folder: ``report.html`` (self-contained) and ``report.pdf``.

Both show first, in a box, the ``warnings`` of ``summary.json`` when MuJoCo warned (an unstable device,
see :mod:`sim.monitor`), then its headline figures (success rate, trial and movement times, Fitts fit,
throughput, error rate, effort; or a task's own ``figures``), a histogram of the hit trials' movement times
(drawn into ``plots/`` as ``movement_time.svg``/``.png`` if missing and the trials have movement times), every
plot in ``plots/``, the device preview when there is one, and the config, seed and library versions.
"""

from __future__ import annotations

import base64
import csv
import html
import json
import textwrap
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.image
import matplotlib.pyplot as plt
from matplotlib.backends.backend_pdf import PdfPages

from sim.files import write_atomic
from sim.plots import MOVEMENT_TIME_PLOT, plot_movement_time
from sim.results import PLOTS, REPORT_HTML, REPORT_PDF, SUMMARY, TRIALS

PAGE_SIZE_IN = (8.27, 11.69)
"""A4 portrait, for the PDF's pages."""
TEXT_WRAP_CHARS = 100
"""Line width of the PDF's config page."""
TEXT_LINES_PER_PAGE = 70
"""Lines of monospace text that fit one PDF page."""


def _number(value: Any, unit: str = "", digits: int = 3) -> str:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return "—"
    return f"{value:.{digits}f}{(' ' + unit) if unit else ''}"


def headline_figures(summary: dict[str, Any]) -> list[tuple[str, str]]:
    """The report's table of figures as (label, formatted value), in reading order."""
    if "figures" in summary:  # the tasks beyond pointing name their own figures (their evaluation.py)
        return [(str(label), str(value)) for label, value in summary["figures"].items()]
    fitts = summary.get("fitts") or {}
    between = summary.get("fitts_between_targets") or {}  # without each episode's first reach, from rest
    throughput = summary.get("throughput") or {}
    effort = summary.get("effort") or {}
    success_rate = summary.get("success_rate")
    return [
        ("Trials", str(summary.get("trials", "—"))),
        ("Hits", str(summary.get("hits", "—"))),
        ("Success rate", _number(100 * success_rate, "%", 1) if isinstance(success_rate, int | float) else "—"),
        ("Mean trial time", _number(summary.get("mean_trial_time_s"), "s")),
        ("Mean movement time (hits)", _number(summary.get("mean_movement_time_s"), "s")),
        ("Fitts a", _number(fitts.get("a_s"), "s", 4) if "error" not in fitts else fitts["error"]),
        ("Fitts b", _number(fitts.get("b_s_per_bit"), "s/bit", 4) if "error" not in fitts else "—"),
        ("Fitts R²", _number(fitts.get("r_squared"), "", 4) if "error" not in fitts else "—"),
        ("Fitts b between targets", _number(between.get("b_s_per_bit"), "s/bit", 4)),
        ("Fitts R² between targets", _number(between.get("r_squared"), "", 4)),
        (
            "Effective throughput",
            _number(throughput.get("throughput_bits_per_s"), "bits/s") if "error" not in throughput else "—",
        ),
        ("Error rate", _number(throughput.get("error_rate"), "", 3) if "error" not in throughput else "—"),
        ("Effort per trial", _number(effort.get("mean_per_trial"), "", 4)),
        ("Effort per step", _number(effort.get("mean_per_step"), "", 4)),
        *(
            (
                f"Peak velocity, widths {100 * group['width_min_m']:.1f}-{100 * group['width_max_m']:.1f} cm",
                f"{_number(group['mean_peak_velocity_per_s'], 'D/s')} at {_number(group['mean_time_to_peak_s'], 's')}",
            )
            for group in summary.get("peak_velocity_by_width") or []
        ),
        *(
            (
                f"Radii {band['band']}",
                f"{band['trials']} trials, {_number(100 * band['success_rate'], '%', 1)} hit, movement "
                f"{_number(band['mean_movement_time_s'], 's')}, trial {_number(band['mean_trial_time_s'], 's')}, "
                f"overshoot {_number(band['mean_overshoot_m'], 'm', 3)}, fingertip speed while dwelling "
                f"{_number(band.get('mean_dwell_speed_m_per_s'), 'm/s', 3)}",
            )
            for band in summary.get("by_radius_band") or []
        ),
    ]


def policy_rate(summary: dict[str, Any]) -> str:
    """The policy's rate, "policy at X Hz (its training rate)" or "... (trained at Y Hz)"; a summary written
    before the training rate was says the rate alone."""
    rate, trained = summary.get("rate_hz", "?"), summary.get("trained_rate_hz")
    if trained is None:
        return f"policy at {rate} Hz"
    return f"policy at {rate:g} Hz ({'its training rate' if rate == trained else f'trained at {trained:g} Hz'})"


def perception_text(summary: dict[str, Any]) -> str:
    """What the evaluated user perceives, in a sentence; "" for a summary written before it was recorded."""
    perception = summary.get("perception")
    if not perception:
        return ""
    if perception["kind"] == "vision":
        width, height = perception.get("eye_px") or ("?", "?")
        taught = f", taught by {perception['teacher']}" if perception.get("teacher") else ""
        fovea, foveal = perception.get("fovea"), ""
        if fovea:
            (across, down), angle = fovea["px"], fovea["fovy_deg"]
            foveal = f" and a {across}x{down} fovea over {angle:g}° that follows the fingertip"
        channels = "+".join(perception["eye_channels"])
        return f"A user that sees: {channels} through a {width}x{height} eye{foveal}{taught}."
    return "A privileged user: it reads the target's coordinates instead of seeing it."


def warning_text(summary: dict[str, Any]) -> str | None:
    """The designer's sentence of the summary's ``warnings`` entry; None when MuJoCo never warned."""
    warnings = summary.get("warnings")
    return str(warnings.get("message", "MuJoCo warned during the evaluation.")) if warnings else None


def _hit_movement_times_s(trials_csv: Path) -> list[float] | None:
    """None for a table without movement times (the tasks beyond pointing)."""
    if not trials_csv.is_file():
        return []
    with open(trials_csv, newline="") as file:
        reader = csv.DictReader(file)
        if "movement_time_s" not in (reader.fieldnames or ()):
            return None
        return [float(row["movement_time_s"]) for row in reader if row.get("hit") == "1"]


def inline_svg(path: Path) -> str:
    """The ``<svg>`` element of an SVG file, without its XML declaration and DOCTYPE."""
    text = path.read_text(encoding="utf-8")
    start = text.find("<svg")
    return text[start:] if start >= 0 else ""


def html_document(title: str, body: str) -> str:
    """A self-contained HTML page in the reports' style; ``title`` and ``body`` already escaped."""
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ font-family: sans-serif; max-width: 60em; margin: 2em auto; }}
table {{ border-collapse: collapse; }}
th, td {{ text-align: left; padding: 0.2em 1em 0.2em 0; border-bottom: 1px solid #ddd; }}
figure {{ margin: 1em 0; }} figure svg {{ max-width: 100%; height: auto; }}
pre {{ background: #f6f6f6; padding: 1em; overflow-x: auto; }}
.warning {{ border: 2px solid #b00; background: #fdecea; padding: 0.6em 1em; }}
</style>
</head>
<body>
{body}</body>
</html>
"""


def _html(summary: dict[str, Any], plot_svgs: list[Path], preview_png: bytes | None) -> str:
    escape = html.escape
    rows = "\n".join(
        f"<tr><th>{escape(label)}</th><td>{escape(value)}</td></tr>" for label, value in headline_figures(summary)
    )
    plots = "\n".join(
        f"<figure><figcaption>{escape(path.stem)}</figcaption>{inline_svg(path)}</figure>" for path in plot_svgs
    )
    preview = (
        '<h2>Device</h2>\n<img alt="device preview" src="data:image/png;base64,'
        f'{base64.b64encode(preview_png).decode("ascii")}">'
        if preview_png is not None
        else ""
    )
    versions = "\n".join(
        f"<tr><th>{escape(str(name))}</th><td>{escape(str(version))}</td></tr>"
        for name, version in (summary.get("versions") or {}).items()
    )
    config = escape(json.dumps(summary.get("config", {}), indent=2, sort_keys=True))
    task_params = escape(json.dumps(summary.get("task_params", {}), indent=2, sort_keys=True))
    warning = warning_text(summary)
    warning_box = f'<p class="warning"><strong>Warning:</strong> {escape(warning)}</p>' if warning else ""
    title = escape(f"Evaluation of {summary.get('user', 'a user')}")
    setup = escape(
        f"{summary.get('episodes', '?')} episodes, {policy_rate(summary)}, "
        f"variant {summary.get('variant', '?')}, seed {summary.get('seed', '?')}. {perception_text(summary)}"
    )
    return html_document(
        title,
        f"""<h1>{title}</h1>
<p>{setup}</p>
{warning_box}
<h2>Figures</h2>
<table>
{rows}
</table>
{preview}
<h2>Plots</h2>
{plots}
<h2>Task as evaluated</h2>
<pre>{task_params}</pre>
<h2>Config the user was trained with</h2>
<pre>{config}</pre>
<h2>Library versions</h2>
<table>
{versions}
</table>
""",
    )


def text_page(pdf: PdfPages, title: str, lines: list[str]) -> None:
    fig = plt.figure(figsize=PAGE_SIZE_IN)
    fig.text(0.07, 0.95, title, fontsize=16, weight="bold", va="top")
    fig.text(0.07, 0.91, "\n".join(lines), family="monospace", fontsize=8, va="top")
    pdf.savefig(fig)
    plt.close(fig)


def text_pages(pdf: PdfPages, title: str, lines: list[str]) -> None:
    """As many pages of ``lines`` as they need, each with ``title``."""
    for start in range(0, len(lines), TEXT_LINES_PER_PAGE):
        text_page(pdf, title, lines[start : start + TEXT_LINES_PER_PAGE])


def image_page(pdf: PdfPages, title: str, png: Path) -> None:
    fig, ax = plt.subplots(figsize=PAGE_SIZE_IN)
    ax.imshow(matplotlib.image.imread(png))
    ax.set_axis_off()
    ax.set_title(title)
    pdf.savefig(fig)
    plt.close(fig)


def _write_pdf(tmp: Path, summary: dict[str, Any], plot_pngs: list[Path], preview_png: Path | None) -> None:
    figures = headline_figures(summary)
    width = max(len(label) for label, _ in figures)
    details = json.dumps({"seed": summary.get("seed"), "task_as_evaluated": summary.get("task_params", {}),
                          "config": summary.get("config", {}), "versions": summary.get("versions", {})},
                         indent=2, sort_keys=True)  # fmt: skip
    detail_lines = [
        wrapped for line in details.splitlines() for wrapped in textwrap.wrap(line, TEXT_WRAP_CHARS) or [""]
    ]
    warning = warning_text(summary)
    warning_lines = [*textwrap.wrap(f"WARNING: {warning}", TEXT_WRAP_CHARS), ""] if warning else []
    with PdfPages(tmp) as pdf:
        text_page(
            pdf,
            f"Evaluation of {summary.get('user', 'a user')}",
            [
                f"{summary.get('episodes', '?')} episodes, {policy_rate(summary)}, "
                f"variant {summary.get('variant', '?')}, seed {summary.get('seed', '?')}",
                *textwrap.wrap(perception_text(summary), TEXT_WRAP_CHARS),
                "",
                *warning_lines,
                *(f"{label:<{width}}  {value}" for label, value in figures),
            ],
        )
        if preview_png is not None:
            image_page(pdf, "Device", preview_png)
        for png in plot_pngs:
            image_page(pdf, png.stem, png)
        text_pages(pdf, "Seed, config and library versions", detail_lines)
        info = pdf.infodict()
        info["Title"] = f"simuser evaluation of {summary.get('user', '')}"
        info["CreationDate"] = datetime.now(UTC)


def write_report(results_dir: Path, device_preview_png: Path | None = None) -> tuple[Path, Path]:
    """Write ``report.html`` and ``report.pdf`` of the evaluation in ``results_dir`` and return their paths."""
    summary = json.loads((results_dir / SUMMARY).read_text())
    plot_dir = results_dir / PLOTS
    if not (plot_dir / f"{MOVEMENT_TIME_PLOT}.svg").is_file() or not (plot_dir / f"{MOVEMENT_TIME_PLOT}.png").is_file():
        movement_times = _hit_movement_times_s(results_dir / TRIALS)
        if movement_times is not None:
            plot_movement_time(movement_times, plot_dir)
    plot_svgs = sorted(plot_dir.glob("*.svg"))
    plot_pngs = sorted(plot_dir.glob("*.png"))
    preview = device_preview_png if device_preview_png is not None and device_preview_png.is_file() else None
    preview_bytes = preview.read_bytes() if preview is not None else None
    html_path, pdf_path = results_dir / REPORT_HTML, results_dir / REPORT_PDF
    document = _html(summary, plot_svgs, preview_bytes)
    write_atomic(html_path, lambda tmp: tmp.write_text(document, encoding="utf-8"))
    write_atomic(pdf_path, lambda tmp: _write_pdf(tmp, summary, plot_pngs, preview))
    return html_path, pdf_path
