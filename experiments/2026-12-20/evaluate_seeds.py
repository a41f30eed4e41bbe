"""A user's headline figures over several evaluation seeds, at the rate it was trained at (issue 17's figures).

    .venv/bin/python experiments/2026-12-20/evaluate_seeds.py USER [--seeds 1000 2000 3000 4000 5000]
        [--episodes 100] [--cores 0 1] [--task-params '{"device_path": ...}']

Runs the seeds on the listed cores, one evaluation per core at a time, and prints one JSON line per seed with the
task's headline figures, then one with the mean and range of each over the seeds. The seeds are not the ones a
test asserts on, and USER is a run folder's final policy: no checkpoint is chosen by these figures.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import statistics
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

#: The figures of each task's summary (dotted paths into summary.json).
HEADLINES = {
    "pointing": ["success_rate", "fitts.r_squared", "fitts.a_s", "fitts.b_s_per_bit", "mean_trial_time_s"],
    "choice_reaction": ["accuracy", "mean_reaction_time_s", "mean_episode_time_s"],
    "tracking": ["inside_fraction", "by_f_max_hz.0.5.inside_fraction", "mean_distance_m"],
    "remote_driving": [
        "parked_at_end_rate",
        "parked_at_end_rate_started_outside",
        "episodes_started_outside",
        "mean_time_to_park_started_outside_s",
        "started_outside_by_direction.right.parked_at_end_rate",
        "started_outside_by_direction.left.parked_at_end_rate",
    ],
    "device": ["success_rate", "sequences.success_rate", "mean_operate_time_s"],
}


def _pick(summary: dict[str, Any], path: str) -> Any:
    value: Any = summary
    for part in _parts(path):
        if not isinstance(value, dict) or part not in value:
            return None
        value = value[part]
    return value


def _parts(path: str) -> list[str]:
    """``by_f_max_hz.0.5.inside_fraction`` -> by_f_max_hz, 0.5, inside_fraction (a key may hold a dot)."""
    parts, pieces = [], path.split(".")
    while pieces:
        piece = pieces.pop(0)
        if piece.isdigit() and pieces and pieces[0].isdigit():
            piece = f"{piece}.{pieces.pop(0)}"
        parts.append(piece)
    return parts


def _pin(cores: Any) -> None:
    """Each worker process takes a core of its own."""
    os.sched_setaffinity(0, {cores.get()})


def _one(job: tuple[str, int, int, dict[str, Any]]) -> dict[str, Any]:
    user, seed, episodes, task_params = job
    from sim.evaluation import evaluate

    with tempfile.TemporaryDirectory() as out:
        summary = evaluate(user, Path(out), episodes=episodes, seed=seed, task_params=task_params or None)
    figures = {path: _pick(summary, path) for path in HEADLINES.get(summary["task"], ["success_rate"])}
    return {"seed": seed, "trials": summary["trials"], "rate_hz": summary["rate_hz"], **figures}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("user")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1000, 2000, 3000, 4000, 5000])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--cores", type=int, nargs="+", default=sorted(os.sched_getaffinity(0)))
    parser.add_argument("--task-params", type=json.loads, default={})
    args = parser.parse_args()
    jobs = [(args.user, seed, args.episodes, args.task_params) for seed in args.seeds]
    cores: Any = multiprocessing.get_context("spawn").Queue()
    for core in args.cores:
        cores.put(core)
    lines = []
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=len(args.cores), mp_context=context, initializer=_pin,
                             initargs=(cores,)) as pool:  # fmt: skip
        for line in pool.map(_one, jobs):
            lines.append(line)
            print(json.dumps(line), flush=True)
    overall: dict[str, Any] = {"user": args.user, "seeds": args.seeds, "episodes": args.episodes}
    for key in lines[0]:
        values = [line[key] for line in lines if isinstance(line[key], int | float)]
        if key != "seed" and values:
            overall[key] = {"mean": round(statistics.mean(values), 4), "range": [min(values), max(values)]}
    print(json.dumps(overall), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
