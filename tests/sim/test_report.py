import csv
import json
import struct
from pathlib import Path

from sim.devices import encode_png
from sim.report import write_report

SUMMARY = {
    "user": "<script>alert(1)</script>",
    "episodes": 2,
    "rate_hz": 20.0,
    "variant": "random",
    "seed": 7,
    "trials": 4,
    "hits": 3,
    "success_rate": 0.75,
    "mean_trial_time_s": 0.9,
    "mean_movement_time_s": 0.6,
    "effort": {"mean_per_trial": 1.25, "mean_per_step": 0.05},
    "fitts": {"a_s": 0.1234, "b_s_per_bit": 0.2345, "r_squared": 0.8765, "n_groups": 3, "n_trials": 3},
    "fitts_between_targets": {"a_s": 0.05, "b_s_per_bit": 0.1543, "r_squared": 0.9345, "n_groups": 3, "n_trials": 2},
    "throughput": {"throughput_bits_per_s": 4.5, "error_rate": 0.25},
    "config": {"task": {"name": "pointing & <clicking>"}},
    "versions": {"mujoco": "4.0.1"},
}


def results_folder(tmp_path: Path) -> Path:
    (tmp_path / "summary.json").write_text(json.dumps(SUMMARY))
    with open(tmp_path / "trials.csv", "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=["trial", "movement_time_s", "hit"])
        writer.writeheader()
        writer.writerows({"trial": i, "movement_time_s": 0.5 + 0.1 * i, "hit": int(i < 3)} for i in range(4))
    return tmp_path


def test_report_shows_the_summary_escaped_in_html_and_pdf(tmp_path: Path) -> None:
    import numpy as np

    folder = results_folder(tmp_path)
    preview = tmp_path / "preview.png"
    preview.write_bytes(encode_png(np.full((6, 8, 3), 200, dtype=np.uint8)))
    html_path, pdf_path = write_report(folder, preview)
    page = html_path.read_text()
    assert "75.0 %" in page
    assert "0.1234 s" in page and "0.2345 s/bit" in page and "0.8765" in page
    assert "0.1543 s/bit" in page and "0.9345" in page
    assert "4.500 bits/s" in page and "0.250" in page
    assert "&lt;script&gt;" in page and "<script>" not in page
    assert "pointing &amp; &lt;clicking&gt;" in page
    assert "data:image/png;base64," in page and "<svg" in page
    assert (folder / "plots" / "movement_time.svg").is_file() and (folder / "plots" / "movement_time.png").is_file()
    pdf = pdf_path.read_bytes()
    assert pdf.startswith(b"%PDF")
    # Title, device, histogram and config pages ("/Type /Pages" is the page tree, not a page).
    assert pdf.count(b"/Type /Page") - pdf.count(b"/Type /Pages") >= 2
    assert not list(folder.glob(".*.tmp"))


def test_png_header_names_the_image_size() -> None:
    import numpy as np

    png = encode_png(np.zeros((3, 5, 3), dtype=np.uint8))
    assert struct.unpack(">II", png[16:24]) == (5, 3)


def test_report_puts_mujocos_warning_first(tmp_path: Path) -> None:
    message = "The simulation was unstable in 1 of 2 episodes (NaN at joint 'pointing/device/<dial>')."
    folder = results_folder(tmp_path)
    (folder / "summary.json").write_text(json.dumps({"warnings": {"message": message}, **SUMMARY}))
    html_path, pdf_path = write_report(folder)
    page = html_path.read_text()
    box = '<p class="warning"><strong>Warning:</strong> The simulation was unstable in 1 of 2 episodes'
    assert box in page and "&lt;dial&gt;" in page
    assert page.index(box) < page.index("<h2>Figures</h2>")
    assert pdf_path.read_bytes().startswith(b"%PDF")


def test_report_without_warnings_has_no_warning_box(tmp_path: Path) -> None:
    html_path, _ = write_report(results_folder(tmp_path))
    assert 'class="warning"' not in html_path.read_text().split("</style>")[1]
