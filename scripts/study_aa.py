"""A/A studies: the same device evaluated twice with different seeds, compared as a study is; how often the
statistics call a difference that is not there.

Each repeat evaluates the shipped pointing user on a six-target panel twice (seeds 1000 r and 10⁶ + 1000 r, in processes
of their own, ``--workers`` at a time) and runs `sim.studies.statistics.analyse` on the pair. Prints a JSON line
per repeat and a last line with how many of the repeats found a significant difference in each metric at
α = 0.05; a sound test finds one in about 5 % of them.

    .venv/bin/python scripts/study_aa.py [--repeats 40] [--episodes 5] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from study_fanout import PANEL_XML

PLACEMENT = {"device_position_m": (0.55, -0.1, 0.0), "device_euler_deg": (0.0, 0.0, 0.0)}


def seed_of(repeat: int, side: str) -> int:
    """Episode i of an evaluation is seeded seed + i, so the two sides' seeds lie far apart: no episode twice."""
    return 1_000_000 * (side == "B") + 1000 * repeat


def evaluate_once(device: str, out_dir: str, seed: int, episodes: int) -> None:
    import torch

    from sim.evaluation import evaluate

    torch.set_num_threads(1)
    task_params = {"device_path": device, "targets_per_episode": 6, **PLACEMENT}
    evaluate("pointing", Path(out_dir), episodes=episodes, variant="device", seed=seed, task_params=task_params)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=40)
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--alpha", type=float, default=0.05)
    args = parser.parse_args()
    from sim.studies.statistics import analyse, load_condition

    significant: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        device = root / "six.xml"
        device.write_text(PANEL_XML)
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=args.workers, mp_context=context) as pool:
            runs = {
                (repeat, side): pool.submit(
                    evaluate_once, str(device), str(root / f"{repeat}{side}"), seed_of(repeat, side), args.episodes
                )
                for repeat in range(args.repeats)
                for side in "AB"
            }
            for repeat in range(args.repeats):
                for side in "AB":
                    runs[(repeat, side)].result()
                conditions = [load_condition(side, root / f"{repeat}{side}") for side in "AB"]
                analysis = analyse(conditions, alpha=args.alpha, seed=repeat)
                metrics: dict[str, Any] = analysis["comparisons"][0]["metrics"]
                line = {"repeat": repeat}
                for name, entry in metrics.items():
                    p = entry.get("p")
                    line[name] = entry.get("error", "no p-value") if p is None else round(p, 4)
                    significant[name] = significant.get(name, 0) + int(bool(entry.get("significant")))
                print(json.dumps(line), flush=True)
    print(json.dumps({"repeats": args.repeats, "episodes": args.episodes, "alpha": args.alpha,
                      "significant": significant}))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
