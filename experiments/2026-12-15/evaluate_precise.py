"""Issue 15's figures for a pointing user, over several evaluation seeds: its own task (for the users trained
here, the issue's range: 1-15 cm log-uniform radii 35-65 cm in front of the shoulder) and the paper's task
(5-15 cm on its plane), at the rate the user was trained at.

    .venv/bin/python experiments/2026-12-15/evaluate_precise.py USER [--seeds 1000 2000 3000 4000 5000]
        [--episodes 100] [--task own|issue|paper|iso] [--out DIR] [--max-reach-m M] [--no-panels]

Prints one JSON line per seed (success overall and by radius band, Fitts a, b, R², peak velocity by width,
throughput) and a last line with the mean and range of each over the seeds. The seeds are not the ones a test
asserts on, and no checkpoint is chosen by them: USER is a run folder's final policy (or its latest checkpoint).
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import tempfile
from pathlib import Path
from typing import Any

from sim.evaluation import evaluate

#: The paper's task (§4.2): 5-15 cm radii, uniform, on its plane 55 cm ahead, consecutive targets 30 cm apart.
PAPER = {
    "target_radius_min_m": 0.05, "target_radius_max_m": 0.15, "target_radius_distribution": "uniform",
    "plane_offset_forward_m": 0.55, "plane_depth_m": 0.0, "min_target_distance_m": 0.30, "backdrop_share": 0.0,
}  # fmt: skip
#: Issue 15's range, whatever the user trained on: 1-15 cm log-uniform radii, 35-65 cm ahead, 30 cm each way.
ISSUE = {
    "target_radius_min_m": 0.01, "target_radius_max_m": 0.15, "target_radius_distribution": "log_uniform",
    "plane_offset_forward_m": 0.50, "plane_depth_m": 0.3, "plane_width_m": 0.6, "plane_height_m": 0.6,
    "min_target_distance_m": 0.05,
}  # fmt: skip
#: Participant U1's ISO 9241-9 condition in the paper: 13 targets of 5 cm radius on a 15 cm circle, 55 cm ahead.
ISO_U1 = {"plane_offset_forward_m": 0.55, "iso_target_count": 13, "iso_target_radius_m": 0.05,
          "iso_circle_radius_m": 0.15, "targets_per_episode": 13}  # fmt: skip


def figures(summary: dict[str, Any]) -> dict[str, Any]:
    fitts, throughput = summary.get("fitts", {}), summary.get("throughput", {})
    bands = {band["band"]: band["success_rate"] for band in summary.get("by_radius_band", [])}
    peaks = [round(group["mean_peak_velocity_per_s"], 3) for group in summary.get("peak_velocity_by_width", [])]
    return {
        "success": summary["success_rate"],
        **{f"success {band}": rate for band, rate in bands.items()},
        "trial_time_s": summary.get("mean_trial_time_s"),
        "a_s": fitts.get("a_s"),
        "b_s_per_bit": fitts.get("b_s_per_bit"),
        "r_squared": fitts.get("r_squared"),
        "throughput_bits_per_s": throughput.get("throughput_bits_per_s"),
        "error_rate": throughput.get("error_rate"),
        "peak_velocity_widest_first": peaks,
        "peaks_fall_with_width": all(a > b for a, b in itertools.pairwise(peaks)) if peaks else None,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("user")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1000, 2000, 3000, 4000, 5000])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--task", choices=["own", "issue", "paper", "iso"], default="own")
    parser.add_argument("--out", help="keep each seed's results under this folder")
    parser.add_argument("--max-reach-m", type=float, help="draw random targets no farther than this from the shoulder")
    parser.add_argument("--no-panels", action="store_true",
                        help="no target on a backdrop panel (a student trained with task_params.backdrop_share, "
                             "on its teacher's task)")  # fmt: skip
    args = parser.parse_args()
    params, variant = {
        "own": ({}, None),
        "issue": (ISSUE, "random"),
        "paper": (PAPER, "random"),
        "iso": (ISO_U1, "iso"),
    }[args.task]
    if args.max_reach_m is not None:
        params = {**params, "max_reach_m": args.max_reach_m}
    if args.no_panels:
        params = {**params, "backdrop_share": 0.0}
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for seed in args.seeds:
            out = Path(args.out or scratch) / f"{args.task}-{seed}"
            summary = evaluate(args.user, out, episodes=args.episodes, seed=seed, variant=variant, task_params=params)
            row = {"seed": seed, "rate_hz": summary["rate_hz"], **figures(summary)}
            rows.append(row)
            print(json.dumps(row), flush=True)
    overall: dict[str, Any] = {"user": args.user, "task": args.task, "seeds": args.seeds, "episodes": args.episodes}
    for key in rows[0]:
        values = [row.get(key) for row in rows]
        if key != "seed" and all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
            overall[key] = {"mean": statistics.fmean(values), "min": min(values), "max": max(values)}
    overall["peaks_fall_with_width_every_seed"] = all(row["peaks_fall_with_width"] for row in rows)
    print(json.dumps(overall))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
