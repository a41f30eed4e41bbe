"""The ``simuser`` command."""

from __future__ import annotations

import argparse
import sys

from sim.rendering import RenderingUnavailable


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="simuser", description="simuser: simulated users for interface evaluation")
    commands = parser.add_subparsers(dest="command", required=True)
    bench = commands.add_parser("bench", help="measure simulation, rendering and env throughput (JSON lines)")
    bench.add_argument("--seconds", type=float, default=3.0, help="measuring time per figure (default 3)")
    bench.add_argument("--envs", type=int, default=16, help="simulations in the vectorised env (default 16)")
    args = parser.parse_args(argv)

    try:
        if args.command == "bench":
            from sim.bench import BenchConfig, run

            if args.seconds <= 0 or args.envs < 1:
                parser.error("--seconds must be positive and --envs at least 1")
            run(BenchConfig(seconds=args.seconds, vec_envs=args.envs))
    except (RenderingUnavailable, ValueError) as error:
        print(f"simuser: error: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
