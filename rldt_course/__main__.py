"""The command line: ``python -m rldt_course reproduce|sweep|calibrate ...``.

``reproduce`` runs the paper's experiments (section VI) and writes figures and a report
(:func:`rldt_course.report.reproduce`); ``sweep`` runs a grid of agents and environments from a
TOML spec, on this machine or a Dask cluster (:mod:`rldt_course.sweep`); ``calibrate`` kicks the
PyBullet Nao to build the kick table the fast environment samples (:func:`rldt_course.calibration.main`).
"""

from __future__ import annotations

import argparse
import shlex
import sys


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be at least 1")
    return value


def _jobs(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number (use -1 for every core)") from None
    if value == 0 or value < -1:
        raise argparse.ArgumentTypeError(f"{value}: use a positive number of workers, or -1 for every core")
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value}: a seed is a non-negative whole number")
    return value


def reproduce_parser() -> argparse.ArgumentParser:
    from rldt_course.report import ENVIRONMENTS, STAGES

    parser = argparse.ArgumentParser(
        prog="python -m rldt_course reproduce",
        description="Run the paper's experiments (section VI: Figs. 5-8, final policies) and write figures and report.md.",
    )
    parser.add_argument("--quick", action="store_true",
                        help="fewer trials and episodes (about two minutes on two cores); the report says so")
    parser.add_argument("--env", choices=sorted(ENVIRONMENTS), default="table",
                        help="table: the penalty kick sampled from the calibrated kick table (default, fast); "
                             "pybullet: the PyBullet Nao itself (slow); gridworld: the Fig. 2 gridworld demonstration")
    parser.add_argument("--trials", type=_positive, help="trials per algorithm (default 30, quick 10)")
    parser.add_argument("--fixed-episodes", type=_positive,
                        help="episodes of experiment 1, ball 30 mm (default 100, quick 100)")
    parser.add_argument("--random-episodes", type=_positive,
                        help="episodes of experiment 2, random ball (default 1500, quick 200)")
    parser.add_argument("--seed", type=_seed, default=0, help="seed of the experiments (default 0)")
    parser.add_argument("--out", default="results", help="output directory (default results/); a rerun resumes")
    parser.add_argument("--jobs", type=_jobs, default=-1, help="worker processes (default -1: every core)")
    parser.add_argument("--robot-log", help="a real robot's episode log (CSV from the hardware driver) for Fig. 8")
    parser.add_argument("--kick-table", help="another kick table (.npz from `calibrate`) instead of the shipped one "
                                              "(both experiments, unless --fixed-ball-table is given)")
    parser.add_argument("--fixed-ball-table",
                        help="the kick table of experiment 1 (default: the shipped one calibrated with the ball "
                             "placed exactly 30 mm left, as in the paper's simulator)")
    parser.add_argument("--stage", choices=STAGES, default="all",
                        help="all: run, analyse and render (default); run: the experiments only; analyse: the numbers "
                             "from the results already in --out, then render; render: report.md and the figures from "
                             "--out's numbers.json")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    return parser


def reproduce_main(argv: list[str]) -> int:
    parser = reproduce_parser()
    args = parser.parse_args(argv)
    from rldt_course.experiments import FolderInUseError, kept_trials
    from rldt_course.report import reproduce

    try:
        report = reproduce(
            args.out, env=args.env, quick=args.quick, trials=args.trials, seed=args.seed, jobs=args.jobs,
            fixed_episodes=args.fixed_episodes, random_episodes=args.random_episodes, robot_log=args.robot_log,
            kick_table=args.kick_table, fixed_ball_table=args.fixed_ball_table, progress=not args.no_progress,
            stage=args.stage,
            command=" ".join(["python -m rldt_course reproduce", *map(shlex.quote, argv)]),
        )
    except (FileNotFoundError, ValueError) as error:
        parser.error(str(error))
    except FolderInUseError as error:
        print(f"{parser.prog}: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        # Every finished trial is on disk already: say so, and how to go on, instead of a traceback.
        print(f"\ninterrupted: {kept_trials(args.out)} trials kept; rerun the same command to resume", file=sys.stderr)
        return 130
    print(f"wrote {report}")
    return 0


def sweep_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m rldt_course sweep",
        description="Run every point (agent x env) of a TOML sweep spec and write results.csv, summary.md and a "
                    "figure. A rerun with the same --out resumes: finished trials are kept.",
    )
    parser.add_argument("spec", help="the sweep spec (TOML; see sweeps/ for examples)")
    parser.add_argument("--out", required=True, help="output directory")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=_jobs, default=1, help="worker processes on this machine (default 1; -1: every core)")
    where.add_argument("--local-cluster", type=_positive, metavar="N",
                       help="start a Dask LocalCluster of N worker processes on this machine (needs rldt-course[cluster])")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on an existing Dask cluster, e.g. tcp://127.0.0.1:8786 (needs rldt-course[cluster])")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    return parser


def sweep_main(argv: list[str]) -> int:
    parser = sweep_parser()
    args = parser.parse_args(argv)
    from rldt_course import sweep, sweep_summary

    try:
        spec = sweep.load_spec(args.spec)  # every check runs before any trial
        if args.local_cluster is not None or args.scheduler is not None:
            with sweep.dask_backend(scheduler=args.scheduler, local_cluster=args.local_cluster):
                results = sweep.run_sweep(spec, args.out, n_jobs=-1, progress=not args.no_progress)
        else:
            results = sweep.run_sweep(spec, args.out, n_jobs=args.jobs, progress=not args.no_progress)
        summary = sweep_summary.write_summary(
            results, spec, args.out, command=" ".join(["python -m rldt_course sweep", *map(shlex.quote, argv)]))
    except (FileNotFoundError, ValueError, ImportError, ConnectionError) as error:
        parser.error(str(error))
    print(f"wrote {summary} and {summary.parent / 'results.csv'}")
    return 0


COMMANDS = {
    "reproduce": "run the paper's experiments and write figures and a report",
    "sweep": "run a grid of agents and environments from a TOML spec (on this machine or a Dask cluster)",
    "calibrate": "kick the PyBullet Nao to (re)build the kick-outcome table",
}


def main(argv: list[str] | None = None) -> int:
    """Dispatch ``reproduce`` / ``sweep`` / ``calibrate``; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    usage = "usage: python -m rldt_course {reproduce,sweep,calibrate} [options]   (add --help after a command for its options)"
    if not argv or argv[0] in ("-h", "--help"):
        print(usage)
        for name, text in COMMANDS.items():
            print(f"  {name:<10} {text}")
        return 0 if argv else 2
    command, rest = argv[0], argv[1:]
    if command == "reproduce":
        return reproduce_main(rest)
    if command == "sweep":
        return sweep_main(rest)
    if command == "calibrate":
        from rldt_course import calibration

        return calibration.main(rest)
    print(f"{usage}\nerror: unknown command {command!r}: choose from {', '.join(COMMANDS)}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
