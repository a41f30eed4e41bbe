"""Issue 15's desk panel key by key: a pointing user on the 3x4 keypad of 1.5 cm keys tilted 45 degrees as a desk
panel (evaluate_devices.py's "keypad desk 45"), hits and trials per key over several seeds, at the user's own rate.

    .venv/bin/python experiments/2026-12-24/desk_keys.py USER [--seeds 6000] [--episodes 20]

Prints one JSON line per seed (hits / trials overall) and a last line with each key's hits / trials over the seeds,
rows from the far (top) row to the near (bottom) one, columns left to right as the user sees them.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

from sim.evaluation import evaluate

sys.path.insert(0, str(Path(__file__).parents[1] / "2026-12-15"))
from evaluate_devices import DEVICES, PLACEMENTS

FILE, POSITION, EULER = PLACEMENTS["keypad desk 45"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("user")
    parser.add_argument("--seeds", type=int, nargs="+", default=[6000])
    parser.add_argument("--episodes", type=int, default=20)
    args = parser.parse_args()
    hits: Counter[tuple[float, float, float]] = Counter()
    trials: Counter[tuple[float, float, float]] = Counter()
    params = {"device_path": str(DEVICES / FILE), "device_position_m": POSITION, "device_euler_deg": EULER}
    with tempfile.TemporaryDirectory() as scratch:
        for seed in args.seeds:
            out = Path(scratch) / str(seed)
            summary = evaluate(args.user, out, episodes=args.episodes, seed=seed, variant="device", task_params=params)
            print(json.dumps({"seed": seed, "hits": summary["hits"], "trials": summary["trials"]}), flush=True)
            with (out / "trials.csv").open() as file:
                for row in csv.DictReader(file):
                    key = tuple(round(float(row[f"target_{axis}"]), 3) for axis in "xyz")
                    trials[key] += 1
                    hits[key] += row["hit"] in ("1", "True", "true")
    keys = sorted(trials)
    heights = sorted({key[2] for key in keys}, reverse=True)
    table = []
    for height in heights:
        row = sorted((key for key in keys if key[2] == height), key=lambda key: -key[1])
        table.append([f"{hits[key]}/{trials[key]}" for key in row])
    print(json.dumps({"rows_far_to_near": table, "hits": sum(hits.values()), "trials": sum(trials.values()),
                      "near_row_height_m": float(np.min(heights))}))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
