"""``python -m rldt_course calibrate``: kick the PyBullet Nao many times and write the kick-outcome table.

For every ball offset of the sweep and every leg position the robot can reach, run seeded
episodes of the physics penalty kick (``NaoPenaltyKickEnv``) that shift the foot there and kick,
and count what happened:

* per (offset, leg position): kicks, goals, misses, falls while kicking, the ball's image bin
  (what the head camera and the vision gave), MOVEs that arrived there and how many fell;
* the leg positions are the bins of the leg feature, the robot's commanded foot shift over its
  workspace (``FOOT_SHIFT_RANGE_MM``): a position is the start plus its number of MOVEs, the
  same in the physics env and the table (a MOVE past the workspace is a fall in both);
* positions farther out (or in) are tried until every episode heading there fell on the way.

The table (``rldt_course/data/kick_table.npz`` and ``.json`` metadata: seed, kicks, versions,
date, run time, the scoreable offset ranges) is what ``PenaltyKickTableEnv`` samples from.

The sweep is split by ball offset over ``--jobs`` processes (joblib).  Each offset's counts are
saved as soon as they are done (``<out>.partial/``, removed once the table is written), so an
interrupted run resumes where it stopped when started again with the same ``--kicks`` and
``--seed`` (delete that folder to start over, e.g. after changing the robot); every episode's seed
comes from ``(--seed, offset, leg position, kick number)``, so the table does not depend on the
number of processes or on resuming.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from rldt_course.envs.kick_table import KickTable, load_kick_table
from rldt_course.envs.penalty_kick import (
    FOOT_SHIFT_RANGE_MM, KICK, MOVE_IN, MOVE_OUT, SCOREABLE_RATE, NaoPenaltyKickEnv, foot_shift_bin, n_leg_bins,
)
from rldt_course.nao.interface import FALL, GOAL, MISS

DEFAULT_OFFSETS_MM = tuple(float(v) for v in range(0, 141, 10))  # 0, 10, ..., 140 mm (30 mm included)
DEFAULT_KICKS = 8
# The command writes into the current folder by default: an installed package's own folder
# (site-packages) is not the user's to write.  In a checkout, `--out rldt_course/data/kick_table.npz`
# replaces the shipped table.
DEFAULT_OUT = Path("kick_table.npz")


def episode_seed(seed: int, offset_mm: float, leg: int, kick: int) -> int:
    """The seed of one calibration episode, from the run's seed and the episode's place in the sweep."""
    sequence = np.random.SeedSequence([int(seed), int(round(offset_mm * 100)) + 10**6, int(leg) + 1, int(kick)])
    return int(sequence.generate_state(1, dtype=np.uint32)[0])


def calibrate_offset(offset_mm: float, kicks: int, seed: int, robot_factory=None,
                     camera_width: int = 160, camera_height: int = 120,
                     ball_jitter_mm: float | None = None) -> dict[str, np.ndarray]:
    """All counts of one ball offset: kick ``kicks`` times from every reachable leg position.

    Parameters
    ----------
    offset_mm : float
        The ball offset.
    kicks : int
        Episodes per leg position.
    seed : int
        The run's seed.
    robot_factory : callable, optional
        Returns the NaoRobot to use (default: the PyBullet Nao).
    ball_jitter_mm : float, optional
        Ball placement noise of the default robot (default: the robot's own; 0: exact placement).
    """
    robot = robot_factory() if robot_factory is not None else None
    env = NaoPenaltyKickEnv(ball_offset_mm=offset_mm, robot=robot, camera_width=camera_width,
                            camera_height=camera_height, max_steps=10**6, ball_jitter_mm=ball_jitter_mm)
    n_leg = n_leg_bins()
    counts = {name: np.zeros(n_leg, dtype=np.int64)
              for name in ("kicks", "goals", "misses", "kick_falls", "arrivals", "move_falls")}
    ball_bins = np.zeros((n_leg, env.n_ball_bins + 1), dtype=np.int64)
    leg_bins = np.zeros((n_leg, n_leg), dtype=np.int64)  # position -> observed leg bin
    episodes = 0
    try:
        _, info = env.reset(seed=episode_seed(seed, offset_mm, -1, 0))
        start = foot_shift_bin(info["foot_shift_mm"])
        workspace = getattr(env.robot, "foot_shift_range_mm", None)
        if workspace is not None and not np.allclose(workspace, FOOT_SHIFT_RANGE_MM, atol=1e-6):
            raise ValueError(
                f"the robot's foot workspace {tuple(round(v, 3) for v in workspace)} mm is not the leg feature's "
                f"range FOOT_SHIFT_RANGE_MM {FOOT_SHIFT_RANGE_MM}: the table's positions must be the robot's "
                "(set FOOT_SHIFT_RANGE_MM in rldt_course/envs/penalty_kick.py to the workspace)"
            )
        for direction, action in ((+1, MOVE_OUT), (-1, MOVE_IN)):
            first = start if direction > 0 else start - 1
            last = n_leg - 1 if direction > 0 else 0
            for target in range(first, last + direction, direction):
                n_moves = abs(target - start)
                kicked = 0
                for k in range(kicks):
                    observation, info = env.reset(seed=episode_seed(seed, offset_mm, target, k))
                    episodes += 1
                    ball_bins[start, observation[0]] += 1
                    leg_bins[start, observation[1]] += 1
                    position, fell = start, False
                    for _ in range(n_moves):
                        observation, _, terminated, _, info = env.step(action)
                        position += direction
                        counts["arrivals"][position] += 1
                        if terminated:
                            counts["move_falls"][position] += 1
                            fell = True
                            break
                        ball_bins[position, observation[0]] += 1
                        leg_bins[position, observation[1]] += 1
                    if fell:
                        continue
                    _, _, _, _, info = env.step(KICK)
                    counts["kicks"][target] += 1
                    counts[{GOAL: "goals", MISS: "misses", FALL: "kick_falls"}[info["outcome"]]][target] += 1
                    kicked += 1
                if kicked == 0:
                    break  # every episode fell before getting here: farther positions are out of reach
    finally:
        env.close()
        if robot is not None:
            robot.close()
    return dict(counts, ball_bins=ball_bins, leg_bins=leg_bins, start_index=np.int64(start),
                episodes=np.int64(episodes))


def _partial_path(partial_dir: Path, offset_mm: float, kicks: int, seed: int, ball_jitter_mm=None) -> Path:
    jitter = "" if ball_jitter_mm is None else f"_jitter{ball_jitter_mm:g}"
    return partial_dir / f"offset{offset_mm:+08.2f}_kicks{kicks}_seed{seed}{jitter}.npz"


def _run_offset(offset_mm, kicks, seed, partial_dir, robot_factory, camera_width, camera_height, ball_jitter_mm=None):
    path = _partial_path(partial_dir, offset_mm, kicks, seed, ball_jitter_mm)
    if path.is_file():
        with np.load(path) as data:
            return {name: data[name] for name in data.files}
    result = calibrate_offset(offset_mm, kicks, seed, robot_factory, camera_width, camera_height, ball_jitter_mm)
    partial_dir.mkdir(parents=True, exist_ok=True)
    temporary = path.with_suffix(".tmp.npz")
    np.savez_compressed(temporary, **result)
    temporary.replace(path)
    return result


def _versions() -> dict[str, str]:
    import gymnasium
    from importlib import metadata

    import rldt_course

    versions = {"python": platform.python_version(), "numpy": np.__version__, "gymnasium": gymnasium.__version__,
                "rldt_course": rldt_course.__version__}
    try:
        versions["pybullet"] = metadata.version("pybullet")
    except metadata.PackageNotFoundError:
        versions["pybullet"] = "unknown"
    return versions


def robot_source_digest() -> str:
    """SHA-256 of the files that decide a kick (robot, kick engine, scene, URDF): which robot a table describes."""
    import hashlib

    root = Path(__file__).resolve().parent
    files = [root / "nao" / name for name in ("robot.py", "kick_engine.py", "scene.py", "camera.py", "vision.py")]
    from rldt_course.nao.urdf import urdf_path

    try:
        files.append(urdf_path())  # the URDF the robot loads (a checkout's robots/ or the wheel's copy)
    except FileNotFoundError:
        files.append(root.parent / "robots" / "nao_urdf" / "nao.urdf")
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.name.encode())
        digest.update(path.read_bytes() if path.is_file() else b"missing")
    return digest.hexdigest()


def calibrate(offsets_mm=DEFAULT_OFFSETS_MM, kicks: int = DEFAULT_KICKS, seed: int = 0,
              out: str | Path = DEFAULT_OUT, n_jobs: int = 2, robot_factory=None,
              camera_width: int = 160, camera_height: int = 120, progress: bool = True,
              ball_jitter_mm: float | None = None) -> KickTable:
    """Sweep ball offsets x leg positions in the physics penalty kick and write the kick table.

    Parameters
    ----------
    offsets_mm : sequence of float
        Ball offsets to calibrate (increasing, within +-2000 mm).
    kicks : int
        Episodes per (offset, leg position).
    seed : int
        Seed of the whole sweep.
    out : path
        Where to write the table (.npz; the metadata goes next to it as .json).  Finished
        offsets are kept in ``<out>.partial/`` so a rerun resumes.
    n_jobs : int
        Processes (joblib).
    robot_factory : callable, optional
        Picklable callable returning the NaoRobot to calibrate (default: the PyBullet Nao).
    progress : bool
        Show a progress bar.
    ball_jitter_mm : float, optional
        Ball placement noise of the default PyBullet robot, mm (default: the robot's own, 3 mm;
        0 places the ball exactly, as the paper's simulator did in the fixed-ball experiment).

    Returns
    -------
    KickTable
    """
    from joblib import Parallel, delayed
    from tqdm.auto import tqdm

    offsets = [float(v) for v in offsets_mm]
    if not offsets or any(b <= a for a, b in zip(offsets, offsets[1:])):
        raise ValueError(f"offsets {offsets_mm!r} must be a non-empty increasing sequence of mm")
    if any(not np.isfinite(v) or abs(v) > 2000 for v in offsets):
        raise ValueError("every offset must be a finite number of mm within +-2000 mm of the penalty mark")
    if isinstance(kicks, bool) or not isinstance(kicks, (int, np.integer)) or kicks < 1:
        raise ValueError(f"kicks={kicks!r} must be a positive integer")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed={seed!r} must be a non-negative integer")
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, (int, np.integer)) or n_jobs == 0 or n_jobs < -1:
        raise ValueError(f"n_jobs={n_jobs!r}: use a positive number of processes, or -1 for every core")
    if ball_jitter_mm is not None and robot_factory is not None:
        raise ValueError("ball_jitter_mm sets up the default PyBullet robot: build it into robot_factory instead")
    out = Path(out)
    partial_dir = out.with_name(out.stem + ".partial")
    partial_dir.mkdir(parents=True, exist_ok=True)
    source = robot_source_digest()  # before the workers import the robot
    started = time.perf_counter()
    jobs = (delayed(_run_offset)(o, int(kicks), int(seed), partial_dir, robot_factory, camera_width, camera_height,
                                 ball_jitter_mm)
            for o in offsets)
    results = []
    runner = Parallel(n_jobs=n_jobs, return_as="generator")
    for result in tqdm(runner(jobs), total=len(offsets), desc="calibrating offsets", disable=not progress):
        results.append(result)
    elapsed = time.perf_counter() - started

    starts = {int(r["start_index"]) for r in results}
    if len(starts) != 1:
        raise RuntimeError(f"the robot started at different leg positions {starts} across offsets")
    start = starts.pop()
    leg_counts = sum(r["leg_bins"] for r in results)
    positions = np.arange(n_leg_bins())
    leg_bins = np.where(leg_counts.sum(axis=1) > 0, leg_counts.argmax(axis=1), positions)
    stack = {name: np.stack([r[name] for r in results])
             for name in ("kicks", "goals", "misses", "kick_falls", "arrivals", "move_falls", "ball_bins")}
    table = KickTable(
        offsets_mm=np.asarray(offsets), foot_shifts_mm=FOOT_SHIFT_RANGE_MM[0] + 4.0 * positions,
        leg_bins=leg_bins.astype(np.int64), start_index=start, **stack,
    )
    table.metadata = {
        "description": "Kick outcomes of the PyBullet penalty kick per (ball offset, leg position); "
                       "written by `python -m rldt_course calibrate`.",
        "seed": int(seed), "kicks_per_cell": int(kicks), "offsets_mm": offsets,
        "foot_shift_range_mm": list(FOOT_SHIFT_RANGE_MM), "camera": [camera_width, camera_height],
        "episodes": int(sum(int(r["episodes"]) for r in results)),
        "n_jobs": int(n_jobs), "seconds": round(elapsed, 1),
        "date_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "versions": _versions(), "robot": "default PyBullet Nao" if robot_factory is None else repr(robot_factory),
        "ball_jitter_mm": _default_jitter() if ball_jitter_mm is None and robot_factory is None else ball_jitter_mm,
        "scoreable_rate": SCOREABLE_RATE,
        "robot_source_sha256": source,
    }
    table.metadata["scoreable_ranges_mm"] = table.scoreable_ranges()
    table.save(out)
    # The table is written: the per-offset files of this run are no longer needed.
    for offset in offsets:
        _partial_path(partial_dir, offset, int(kicks), int(seed), ball_jitter_mm).unlink(missing_ok=True)
    if not any(partial_dir.iterdir()):
        partial_dir.rmdir()
    return table


def _default_jitter() -> float:
    from rldt_course.nao.robot import BALL_PLACEMENT_JITTER_MM

    return float(BALL_PLACEMENT_JITTER_MM)


def summary(table: KickTable, offset_mm: float = 30.0) -> str:
    """Scoring rate per leg position at one offset, and the scoreable ranges, as text."""
    lines = []
    try:
        i = table.offset_index(offset_mm)
    except ValueError:
        i = None
    if i is not None:
        lines.append(f"ball at {offset_mm:g} mm: scoring rate per leg position (foot shift from the stance hip)")
        for j, shift in enumerate(table.foot_shifts_mm):
            arrivals = table.arrivals[:, j].sum()
            fall = table.move_falls[:, j].sum() / arrivals if arrivals else float("nan")
            if table.kicks[i, j]:
                lines.append(f"  {shift:5.0f} mm: {table.goals[i, j]:3d}/{table.kicks[i, j]:3d} goals "
                             f"({100 * table.goals[i, j] / table.kicks[i, j]:5.1f} %), fall on arrival {fall:.2f}")
            elif arrivals:
                lines.append(f"  {shift:5.0f} mm: never kicked from, fall on arrival {fall:.2f}")
    lines.append("scoreable offsets (mm): " + ", ".join(f"{a:g}-{b:g}" for a, b in table.scoreable_ranges()))
    return "\n".join(lines)


def _parse_offsets(text: str) -> list[float]:
    """``"0:150:2"`` (start:stop:step, stop included) or ``"0,10,30"``."""
    try:
        if ":" in text:
            start, stop, step = (float(v) for v in text.split(":"))
            if step <= 0:
                raise ValueError
            return [float(v) for v in np.round(np.arange(start, stop + step / 2, step), 6)]
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--offsets {text!r}: use start:stop:step in mm (e.g. 0:150:2) or a comma list (e.g. 0,30,80)"
        ) from None


def _check_arguments(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Every argument of the command, checked before a worker starts (``parser.error`` names the bad one)."""
    from rldt_course.envs.penalty_kick import MAX_BALL_OFFSET_MM

    offsets = args.offsets
    if not offsets:
        parser.error("--offsets gives no offset: use start:stop:step in mm (e.g. 0:150:2) or a comma list (e.g. 0,30,80)")
    if not all(np.isfinite(v) for v in offsets):
        parser.error(f"--offsets {offsets}: every offset must be a finite number of mm")
    if any(abs(v) > MAX_BALL_OFFSET_MM for v in offsets):
        parser.error(f"--offsets {offsets}: every offset must lie within +-{MAX_BALL_OFFSET_MM:g} mm of the penalty mark")
    if any(b <= a for a, b in zip(offsets, offsets[1:])):
        parser.error(f"--offsets {offsets}: list the offsets in increasing order, each once (e.g. 10,30)")
    if args.kicks < 1:
        parser.error("--kicks must be at least 1")
    if args.seed < 0:
        parser.error(f"--seed {args.seed}: a seed is a non-negative whole number")
    if args.jobs == 0 or args.jobs < -1:
        parser.error(f"--jobs {args.jobs}: use a positive number of processes, or -1 for every core")
    if args.ball_jitter is not None and not 0.0 <= args.ball_jitter <= 20.0:
        parser.error("--ball-jitter must be a number of mm in [0, 20]")
    out = args.out
    if out.exists() and not out.is_file():
        parser.error(f"--out {out} exists and is not a file: give the path of the .npz table to write")
    folder = out.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir() or not os.access(folder, os.W_OK):
        parser.error(f"--out {out}: cannot write in {folder}; give a path in a folder you can write to")


def main(argv=None) -> int:
    """The ``calibrate`` command."""
    parser = argparse.ArgumentParser(
        prog="python -m rldt_course calibrate",
        description="Kick the PyBullet Nao at every ball offset and leg position; write the kick-outcome table.",
    )
    parser.add_argument("--offsets", type=_parse_offsets, default=list(DEFAULT_OFFSETS_MM),
                        help="ball offsets, mm: start:stop:step or a comma list (default 0:140:10)")
    parser.add_argument("--kicks", type=int, default=None,
                        help=f"kicks per cell (default {DEFAULT_KICKS}; with --identify, per position: 40)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sweep (default 0)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT,
                        help=f"table file (default ./{DEFAULT_OUT}; in a checkout, rldt_course/data/kick_table.npz "
                             "replaces the shipped table)")
    parser.add_argument("--jobs", type=int, default=2, help="processes (default 2)")
    parser.add_argument("--ball-jitter", type=float, default=None, metavar="MM",
                        help="ball placement noise per axis, mm (default: the robot's own, 3 mm; "
                             "0: the exact set-up of the paper's fixed-ball experiment)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--identify", action="store_true",
                        help="instead of a table: identify the robot's unknowns (placement, kick noise, start "
                             "stance, toe) from the paper's measurements of its kick, by kicking, and print each "
                             "target beside its checked value (rldt_course/identification.py): scans propose "
                             "robots, kicking them decides; --kicks sets the kicks per position of the final "
                             "check (default 40, twice that from the start), --jobs its processes")
    parser.add_argument("--check", action="store_true",
                        help="with --identify: only kick the shipped robot (--kicks per position, twice that "
                             "from the start) and compare it with the targets")
    args = parser.parse_args(argv)
    if args.check and not args.identify:
        parser.error("--check goes with --identify")
    if args.identify:
        from rldt_course import identification

        kicks = 40 if args.kicks is None else args.kicks
        if kicks < 1:
            parser.error("--kicks must be at least 1")
        if args.check:
            unknowns = identification.identified()
            achieved = identification.verify(unknowns, kicks=kicks, seed=args.seed, progress=not args.quiet,
                                             start_kicks=2 * kicks)
            table = load_kick_table()  # the shipped random-ball table
            achieved.impossible_band_mm = identification.impossible_band(table) or ()
            for line in identification.report_lines(unknowns, achieved) + identification.band_lines(table):
                print(line)
        else:
            if args.jobs == 0 or args.jobs < -1:
                parser.error(f"--jobs {args.jobs}: use a positive number of processes, or -1 for every core")
            identification.identify(kicks=kicks, seed=args.seed, jobs=args.jobs, progress=not args.quiet)
        return 0
    if args.kicks is None:
        args.kicks = DEFAULT_KICKS
    _check_arguments(parser, args)
    table = calibrate(args.offsets, kicks=args.kicks, seed=args.seed, out=args.out, n_jobs=args.jobs,
                      progress=not args.quiet, ball_jitter_mm=args.ball_jitter)
    print(f"wrote {args.out} ({table.metadata['seconds']:.0f} s)")
    print(summary(table, offset_mm=30.0 if 30.0 in table.offsets_mm else float(table.offsets_mm[0])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
