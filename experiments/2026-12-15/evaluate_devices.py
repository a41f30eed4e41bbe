"""Issue 15's device figures: a pointing user on a 3x4 keypad of 1.5 cm keys (upright 50 cm ahead, and as a desk
panel tilted 45 degrees) and a wall kiosk of six 2.5 cm targets, over several seeds, at the user's own rate.

    .venv/bin/python experiments/2026-12-15/evaluate_devices.py USER [--seeds 7000 8000 9000] [--episodes 20]

Prints a JSON line per device and seed (hits / targets) and a last line with each device's mean and range.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from pathlib import Path

from sim.evaluation import evaluate

DEVICES = Path(__file__).parent / "devices"
#: (device file, position forward/left/up from the shoulder in m, MJCF euler angles in degrees).
PLACEMENTS = {
    "keypad upright": ("keypad.xml", (0.50, -0.10, 0.0), (0.0, 0.0, 0.0)),
    "keypad desk 45": ("keypad.xml", (0.45, -0.15, -0.20), (0.0, 45.0, 0.0)),
    "kiosk wall": ("kiosk.xml", (0.60, -0.10, 0.15), (0.0, 0.0, 0.0)),
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("user")
    parser.add_argument("--seeds", type=int, nargs="+", default=[7000, 8000, 9000])
    parser.add_argument("--episodes", type=int, default=20)
    args = parser.parse_args()
    rates: dict[str, list[float]] = {name: [] for name in PLACEMENTS}
    with tempfile.TemporaryDirectory() as scratch:
        for name, (file, position, euler) in PLACEMENTS.items():
            for seed in args.seeds:
                params = {"device_path": str(DEVICES / file), "device_position_m": position, "device_euler_deg": euler}
                out = Path(scratch) / f"{name}-{seed}"
                summary = evaluate(args.user, out, episodes=args.episodes, seed=seed, variant="device",
                                   task_params=params)  # fmt: skip
                rates[name].append(summary["success_rate"])
                print(json.dumps({"device": name, "seed": seed, "hits": summary["hits"], "trials": summary["trials"],
                                  "success": summary["success_rate"]}), flush=True)  # fmt: skip
    print(json.dumps({name: {"mean": statistics.fmean(r), "min": min(r), "max": max(r)} for name, r in rates.items()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
