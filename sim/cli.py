"""The ``simuser`` command."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from sim.rendering import RenderingUnavailable


def _format_duration(seconds: float) -> str:
    if seconds == float("inf"):
        return "?"
    minutes, secs = divmod(int(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours:d}:{minutes:02d}:{secs:02d}"


def _progress_bar(progress) -> None:
    width = 30
    fraction = min(progress.steps_done / progress.total_steps, 1.0)
    filled = int(fraction * width)
    success = progress.metrics.get("success_rate")
    success_text = f" success {success:.1%}" if success is not None else ""
    line = (
        f"\r[{'#' * filled}{'.' * (width - filled)}] {progress.steps_done:,}/{progress.total_steps:,} steps "
        f"{progress.steps_per_s:,.0f} steps/s ETA {_format_duration(progress.eta_s)}{success_text}"
    )
    print(line, end="", file=sys.stderr, flush=True)


def _train(args: argparse.Namespace) -> None:
    from sim.config import load_config
    from sim.provenance import write_run_provenance
    from sim.start_user import resolve_start_user
    from sim.training import train

    config_file, out = Path(args.config), Path(args.out)
    config = load_config(config_file)
    start = Path(args.init_folder) if args.init_folder else None
    if config.training.init_from and not args.resume:
        start = resolve_start_user(config.training.init_from, start)
    # SIGTERM and SIGINT stop cooperatively: the run ends with a checkpoint that --resume continues.
    stop = threading.Event()
    for signum in (signal.SIGTERM, signal.SIGINT):
        signal.signal(signum, lambda *_: stop.set())
    result = train(
        config, out, resume=args.resume, hooks=[_progress_bar], stop=stop, threads=args.threads, init_folder=start
    )
    write_run_provenance(out, config_file, result.steps_done, result.wall_time_s, start)
    print(file=sys.stderr)
    if result.stopped:
        print(f"stopped at step {result.steps_done:,}; continue with --resume")
    else:
        print(f"trained {result.steps_done:,} steps in {_format_duration(result.wall_time_s)}; policy: {result.policy}")


def _distill(args: argparse.Namespace) -> None:
    from sim.config import load_config
    from sim.distillation import distill
    from sim.provenance import write_run_provenance

    config_file, out = Path(args.config), Path(args.out)
    stop = threading.Event()
    for signum in (signal.SIGTERM, signal.SIGINT):
        signal.signal(signum, lambda *_: stop.set())
    result = distill(
        load_config(config_file), out, teacher=args.teacher, resume=args.resume, hooks=[_progress_bar], stop=stop,
        threads=args.threads,
    )  # fmt: skip
    write_run_provenance(out, config_file, result.steps_done, result.wall_time_s, result.teacher)
    print(file=sys.stderr)
    if result.stopped:
        print(f"stopped at step {result.steps_done:,}; continue with --resume")
    else:
        limit = " (the end of distillation.wall_time_limit_s)" if result.out_of_time else ""
        print(
            f"distilled {result.steps_done:,} steps in {_format_duration(result.wall_time_s)}{limit}; "
            f"policy: {result.policy}"
        )


def _evaluate(args: argparse.Namespace) -> None:
    from sim.evaluation import evaluate

    out = Path(args.out)
    task_params: dict[str, object] = {}
    variant = args.task_variant
    if args.device is not None:
        if not Path(args.device).is_file():
            raise FileNotFoundError(f"no device file {args.device}")
        import dataclasses

        from sim.tasks import task_entry
        from sim.user import load_user

        # Pointing takes the device's target sites as its targets; the device task operates its elements.
        fields = {f.name for f in dataclasses.fields(task_entry(load_user(args.user).config.task).config_class)}
        task_params = {"device_path": str(Path(args.device).resolve())}
        # Unset: where the user was trained with it (or the task's default).
        if args.device_position is not None:
            task_params["device_position_m"] = args.device_position
        if args.device_euler is not None:
            task_params["device_euler_deg"] = args.device_euler
        if "target_sites" in fields:
            task_params["target_sites"] = args.target_sites or ()
        if "variant" in fields:
            variant = variant or "device"
    summary = evaluate(args.user, out, episodes=args.episodes, rate_hz=args.rate_hz, variant=variant,
                       seed=args.seed, task_params=task_params)  # fmt: skip
    if "warnings" in summary:
        print(f"simuser: warning: {summary['warnings']['message']}", file=sys.stderr)
    if "headline" in summary:  # the tasks beyond pointing word their own results
        print(f"{summary['headline']}; results in {out}")
        return
    fitts, between = summary.get("fitts", {}), summary.get("fitts_between_targets", {})
    fitts_text = (
        f"Fitts a = {fitts['a_s']:.3f} s, b = {fitts['b_s_per_bit']:.3f} s/bit, R² = {fitts['r_squared']:.3f}"
        if "a_s" in fitts
        else f"Fitts: {fitts.get('error')}"
    )
    if "a_s" in between:
        fitts_text += (
            f" (between targets, without each episode's first reach: b = {between['b_s_per_bit']:.3f} s/bit, "
            f"R² = {between['r_squared']:.3f})"
        )
    print(
        f"{summary['trials']} trials, success rate {summary['success_rate']:.2%}, "
        f"mean trial time {summary['mean_trial_time_s']:.3f} s; {fitts_text}; results in {out}"
    )


def _study(args: argparse.Namespace) -> None:
    import tomllib

    from sim.studies.run import run_study
    from sim.studies.spec import expand

    study_file, out = Path(args.study), Path(args.out)
    if not study_file.is_file():
        raise FileNotFoundError(f"no study file {study_file}")
    try:
        study = tomllib.loads(study_file.read_text())
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{study_file} is not valid TOML: {error}") from None
    plan = expand(study)
    for condition in plan.conditions:
        # On this machine a user is a shipped name or a run folder, a device a file beside the study.
        user = str(condition.evaluation["user"]).removeprefix("shipped:")
        condition.evaluation["user"] = str((study_file.parent / user).resolve()) if "/" in user else user
        device = condition.evaluation.get("device")
        if isinstance(device, dict) and isinstance(device.get("path"), str):
            path = (study_file.parent / device["path"]).resolve()
            if not path.is_file():
                raise FileNotFoundError(f"condition {condition.name!r}: no device file {path}")
            device["path"] = str(path)
    print(f"{len(plan.conditions)} conditions, {args.workers} at a time", file=sys.stderr)
    analysis = run_study(plan, out, workers=args.workers,
                         progress=lambda name, what: print(f"{name}: {what}", file=sys.stderr, flush=True))  # fmt: skip
    for comparison in analysis["comparisons"]:
        print(comparison["metrics"]["trial_time_s"]["sentence"])
    failed = analysis["failed_conditions"]
    if failed:
        print(f"simuser: warning: {len(failed)} condition(s) failed: {', '.join(failed)}", file=sys.stderr)
    print(f"results in {out} (report.html, report.pdf, analysis.json, trials.csv, trials.parquet)")


def _three_numbers(text: str) -> tuple[float, float, float]:
    try:
        x, y, z = (float(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not three comma-separated numbers") from None
    return x, y, z


def _curve(args: argparse.Namespace) -> None:
    from sim.evaluation import learning_curve

    for point in learning_curve(Path(args.run_dir), episodes=args.episodes, rate_hz=args.rate_hz):
        wall = "?" if point.wall_time_s is None else _format_duration(point.wall_time_s)
        trial = "" if point.mean_trial_time_s is None else f"  trial {point.mean_trial_time_s:.3f} s"
        print(f"step {point.step:>10,}  wall {wall:>8}  success {point.success_rate:6.1%}{trial}", flush=True)


def _bench(args: argparse.Namespace) -> None:
    from sim.bench import BenchConfig, run, run_training

    if args.training:
        from sim.config import load_config

        load_config(Path(args.training))  # a config error is reported before anything starts
        run_training(Path(args.training), args.seconds)
    else:
        run(BenchConfig(seconds=args.seconds, vec_envs=args.envs))


def _provenance(args: argparse.Namespace) -> None:
    from sim.provenance import check_shipped, write_shipped
    from sim.user import SHIPPED_USERS, shipped_users

    problems = []
    for name in args.users or shipped_users():
        folder = SHIPPED_USERS / name
        if not folder.is_dir():
            raise ValueError(f"no shipped user {name!r}; shipped users: {', '.join(shipped_users())}")
        if args.write:
            write_shipped(folder)
        found = check_shipped(folder)
        problems += found
        print(f"{name}: {'ok' if not found else f'{len(found)} problem(s)'}")
    if problems:
        raise ValueError(
            "provenance does not match:\n" + "\n".join(problems) + "\n(after a change that trains the same way, "
            "simuser provenance --write records it anew)"
        )


def main(argv: list[str] | None = None, extra_commands: dict[str, str] | None = None) -> int:
    """``extra_commands`` (name -> help) are listed in the help; whoever passes them runs them."""
    parser = argparse.ArgumentParser(prog="simuser", description="simuser: simulated users for interface evaluation")
    commands = parser.add_subparsers(dest="command", required=True)
    for name, help_text in (extra_commands or {}).items():
        commands.add_parser(name, help=help_text, add_help=False)

    bench = commands.add_parser("bench", help="measure simulation, rendering and env throughput (JSON lines)")
    bench.add_argument("--seconds", type=float, default=3.0, help="measuring time per figure (default 3)")
    bench.add_argument("--envs", type=int, default=16, help="simulations in the vectorised env (default 16)")
    bench.add_argument("--training", metavar="CONFIG",
                       help="instead: training steps/s of CONFIG alone and two at once (use --seconds 60)")  # fmt: skip
    bench.set_defaults(run=_bench)

    train = commands.add_parser("train", help="train a simulated user with PPO from a TOML config")
    train.add_argument("config", help="run config (TOML); see configs/")
    train.add_argument("--out", required=True, help="run folder for config, checkpoints, metrics and policy")
    train.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    train.add_argument("--threads", type=int, default=None,
                       help="CPU threads for physics and PPO (default: every core this process may use); "
                            "give trainings that share a machine a share of its cores each")  # fmt: skip
    train.add_argument("--init-folder", metavar="RUN",
                       help="the run folder that training.init_from = 'run:<config>' names")  # fmt: skip
    train.set_defaults(run=_train)

    distill = commands.add_parser("distill", help="teach a user that sees from one that reads the target (DAgger)")
    distill.add_argument("teacher", metavar="TEACHER", help="the teaching user: a run folder or a shipped user")
    distill.add_argument("config", metavar="CONFIG", help="the student's run config (TOML) with a [distillation] table")
    distill.add_argument("--out", required=True, help="run folder for config, checkpoints, metrics and policy")
    distill.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    distill.add_argument(
        "--threads", type=int, default=None, help="CPU threads (default: every core this process may use)"
    )
    distill.set_defaults(run=_distill)

    evaluate = commands.add_parser("evaluate", help="evaluate a trained user; writes trials, trajectories, summary")
    evaluate.add_argument("user", help="a run folder or the name of a shipped user (e.g. pointing)")
    evaluate.add_argument("--episodes", type=int, default=100, help="episodes to run (default 100)")
    evaluate.add_argument("--rate-hz", type=float, help="policy rate in Hz (default: the rate the user was trained at)")
    evaluate.add_argument("--task-variant", choices=["random", "iso", "device"],
                          help="task variant (default: as trained; 'device' with --device)")  # fmt: skip
    evaluate.add_argument(
        "--device",
        metavar="FILE",
        help="a device (MJCF .xml or .zip): pointing's targets are its target* sites, the device task operates it",
    )
    evaluate.add_argument("--device-position", type=_three_numbers, default=None, metavar="X,Y,Z",
                          help="device origin from the right shoulder: forward,left,up in m (default: as the user "
                               "was trained, else the task's, pointing's 0.55,-0.1,0)")  # fmt: skip
    evaluate.add_argument("--device-euler", type=_three_numbers, default=None, metavar="RX,RY,RZ",
                          help="device orientation, MJCF euler angles in degrees (default: as trained, else "
                               "0,0,0)")  # fmt: skip
    evaluate.add_argument("--target-sites", type=lambda text: tuple(text.split(",")), metavar="A,B,...",
                          help="the device's sites that are targets (default: every site named target*)")  # fmt: skip
    evaluate.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    evaluate.add_argument("--out", required=True, help="folder for the results")
    evaluate.set_defaults(run=_evaluate)

    study = commands.add_parser("study", help="compare interface variants or placements: a design study (TOML)")
    study.add_argument(
        "study", metavar="STUDY", help="study file (TOML): conditions and/or a grid; see docs/studies.md"
    )
    study.add_argument("--out", required=True, help="folder for the conditions' results, the analysis and the report")
    study.add_argument("--workers", type=int, default=1, help="conditions evaluated at once (default 1)")
    study.set_defaults(run=_study)

    curve = commands.add_parser("curve", help="success rate of every checkpoint of a run (writes curve.csv)")
    curve.add_argument("run_dir", metavar="RUN", help="a run folder")
    curve.add_argument("--episodes", type=int, default=10, help="episodes per checkpoint (default 10)")
    curve.add_argument("--rate-hz", type=float, help="policy rate in Hz (default: the rate the user was trained at)")
    curve.set_defaults(run=_curve)

    provenance = commands.add_parser("provenance", help="check the shipped users' provenance.json (or --write it)")
    provenance.add_argument("users", nargs="*", metavar="USER", help="shipped users (default: all)")
    provenance.add_argument("--write", action="store_true",
                            help="derive checksums, steps, wall times and configs anew and write them")  # fmt: skip
    provenance.set_defaults(run=_provenance)

    args = parser.parse_args(argv)
    if args.command == "bench" and (args.seconds <= 0 or args.envs < 1):
        parser.error("--seconds must be positive and --envs at least 1")
    if args.command == "study" and args.workers < 1:
        parser.error("--workers must be at least 1")
    try:
        args.run(args)
    except (RenderingUnavailable, ValueError, FileNotFoundError) as error:
        print(f"simuser: error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("\nsimuser: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
