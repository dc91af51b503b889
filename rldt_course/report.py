"""``python -m rldt_course reproduce``: the experiments of section VI, their figures and a Markdown report.

:func:`reproduce` is the one entry point.  It runs the three stages of :mod:`rldt_course.section_vi`
in order, each leaving its output in ``out_dir`` so that it can be rerun alone (``stage=``):

1. **run** (:mod:`~rldt_course.section_vi.run`): experiment 1 (the ball 30 mm left, 30 trials x 100
   episodes per agent), experiment 1 for R-MAX at every M of the sweep, and experiment 2 (a random
   ball, 30 trials x 1500 episodes); one CSV per trial, so a rerun resumes; ``run.json`` holds the set-up;
2. **analyse** (:mod:`~rldt_course.section_vi.analyse`, :mod:`~rldt_course.section_vi.claims`): every
   number of the report, the paper's claims checked and the measured reasons where they differ, into
   ``numbers.json`` and ``tables/``;
3. **render** (:mod:`~rldt_course.section_vi.render`): ``report.md`` and the figures from ``numbers.json``.

The report puts the paper's numbers (quoted from its text, section VI) and the measured ones in
separately labelled columns, and says where they disagree.  ``report.md`` holds no timings and no
dates, so the same seed gives the same report; the run's timings go to ``timings.json``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pandas as pd

import numpy as np

from rldt_course.experiments import load_results, lock_folder, prepare_folder
from rldt_course.section_vi import analyse, gridworld, render
from rldt_course.section_vi import run as run_stage
from rldt_course.section_vi.config import (  # noqa: F401  (the names notebooks and the command line import from here)
    ALGORITHMS, ENVIRONMENTS, FULL, GRIDWORLD_FULL, GRIDWORLD_ID, GRIDWORLD_KNOWN_THRESHOLD, GRIDWORLD_QUICK, PAPER, QUICK,
    SHARE_TOLERANCE, Sizes,
)

STAGES = ("all", "run", "analyse", "render")


def reproduce(out_dir: str | Path = "results", *, env: str = "table", quick: bool = False, trials: int | None = None,
              seed: int = 0, jobs: int = -1, fixed_episodes: int | None = None, random_episodes: int | None = None,
              robot_log: str | Path | None = None, kick_table: str | Path | None = None,
              fixed_ball_table: str | Path | None = None, progress: bool = True, command: str | None = None,
              stage: str = "all") -> Path:
    """Run the section VI experiments, draw the figures and write ``report.md``; returns its path
    (with ``stage="run"``, the output directory: no report is written).

    Parameters
    ----------
    out_dir : path
        Where the figures, results, tables and the report go (a rerun with the same set-up
        resumes the trials already there).
    env : {"table", "pybullet", "gridworld"}
        The penalty kick from the physics-calibrated table (default, fast), the PyBullet Nao
        itself (slow), or the Fig. 2 gridworld (a demonstration of the pipeline on the three agents).
    quick : bool
        Fewer trials and episodes (see ``QUICK``); the report says so.
    trials, fixed_episodes, random_episodes : int, optional
        Override the number of trials and the episodes of experiments 1 and 2.
    seed : int
        The experiments' seed (trial t of each experiment is seeded from (seed, t)).
    jobs : int
        joblib workers (-1: every core).
    robot_log : path, optional
        A real robot's episode log (the hardware driver's CSV) to draw in Fig. 8.
    kick_table : path, optional
        Another kick table for the table env and the policy analysis (default: the shipped one).
        Given alone, it serves both experiments.
    fixed_ball_table : path, optional
        The kick table of experiment 1 (default: the shipped ``"fixed_ball"`` table, the ball
        placed exactly 30 mm left as in the paper's simulator; with ``kick_table`` given, that one).
        On ``env="pybullet"`` experiment 1 places the ball without noise instead.
    progress : bool
        Progress bars.
    command : str, optional
        The command line to quote in the report.
    stage : {"all", "run", "analyse", "render"}
        Run every stage (default), or one alone: ``"run"`` the experiments only; ``"analyse"`` the
        numbers from the results already in ``out_dir``, then render; ``"render"`` the report and
        figures from ``out_dir/numbers.json``.  The set-up options are read from ``out_dir/run.json``
        for the last two.

    Raises
    ------
    ValueError
        For a bad argument (sizes below 1, an ``out_dir`` that is not a folder, a damaged kick table).
    rldt_course.experiments.FolderInUseError
        If another run is using ``out_dir`` (the folder is locked while a run writes to it).
    """
    if stage not in STAGES:
        raise ValueError(f"stage={stage!r} is not one of {list(STAGES)}: use 'all' (default), 'run', 'analyse' or 'render'")
    setup = None
    if stage not in ("analyse", "render"):
        setup = _setup(env, quick, trials, fixed_episodes, random_episodes, seed, kick_table, fixed_ball_table, command)
    robot = _read_robot_log(robot_log) if robot_log is not None else None
    with lock_folder(prepare_folder(out_dir, "--out")) as out_dir:  # a second run on this folder is told it is in use
        if setup is None:
            return _rerun(out_dir, stage, robot)
        return _run_stages(setup, out_dir, stage, robot, jobs, progress)


def _run_stages(setup: run_stage.RunSetup, out_dir: Path, stage: str, robot, jobs: int, progress: bool) -> Path:
    """Stage 1, then (unless ``stage="run"``) stages 2 and 3, with the timings in ``timings.json``."""
    if setup.env == "gridworld":
        timings = gridworld.run_gridworld(setup, out_dir, n_jobs=jobs, progress=progress)
    else:
        timings = run_stage.run_penalty_kick(setup, out_dir, n_jobs=jobs, progress=progress)
    if stage == "run":
        (out_dir / "timings.json").write_text(json.dumps(timings, indent=2) + "\n")
        return out_dir
    started = time.perf_counter()
    _analyse(setup, out_dir, robot)
    report = _render(out_dir)
    timings["analysis_s"] = round(time.perf_counter() - started, 2)
    (out_dir / "timings.json").write_text(json.dumps(timings, indent=2) + "\n")
    return report


def _setup(env, quick, trials, fixed_episodes, random_episodes, seed, kick_table, fixed_ball_table,
           command) -> run_stage.RunSetup:
    """The run's set-up from the options, with a clear error for each bad one."""
    if env not in ENVIRONMENTS:
        raise ValueError(f"env={env!r} is not one of {sorted(ENVIRONMENTS)}: use 'table' (default), 'pybullet' or 'gridworld'")
    sizes = _run_sizes(env, quick, trials, fixed_episodes, random_episodes)
    command = command or "python -m rldt_course reproduce"
    if env == "gridworld":
        return run_stage.RunSetup(env=env, env_id=ENVIRONMENTS[env], quick=quick, sizes=sizes, seed=seed, command=command,
                                  random_table="", fixed_table="", random_env_kwargs={}, fixed_env_kwargs={},
                                  known_threshold=GRIDWORLD_KNOWN_THRESHOLD, m_sweep=())
    return run_stage.setup_run(env, sizes, quick=quick, seed=seed, command=command, kick_table=kick_table,
                               fixed_ball_table=fixed_ball_table)


def _run_sizes(env: str, quick: bool, trials, fixed_episodes, random_episodes) -> Sizes:
    """The run's sizes: the defaults of ``env`` and ``quick``, overridden by the arguments that are given (not None)."""
    sizes = (GRIDWORLD_QUICK if quick else GRIDWORLD_FULL) if env == "gridworld" else (QUICK if quick else FULL)
    given = {"trials": trials, "fixed_episodes": fixed_episodes, "random_episodes": random_episodes}
    for label, value in given.items():
        # 0 is a mistake to report, not a request for the default.
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1):
            raise ValueError(f"{label}={value!r} must be a positive whole number (or None for the default)")
    return Sizes(trials=sizes.trials if trials is None else int(trials),
                 episodes_fixed=sizes.episodes_fixed if fixed_episodes is None else int(fixed_episodes),
                 episodes_random=sizes.episodes_random if random_episodes is None else int(random_episodes))


def _read_robot_log(path) -> pd.DataFrame:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no robot log at {path}: pass the episode CSV the hardware driver wrote")
    if path.suffix in (".jsonl", ".json"):
        from rldt_course.hardware.recording import read_episode_log

        return read_episode_log(path)
    return load_results(path)


def _analyse(setup: run_stage.RunSetup, out_dir: Path, robot: pd.DataFrame | None) -> None:
    """Stage 2: ``numbers.json`` and ``tables/`` from the results in ``out_dir``."""
    if setup.env == "gridworld":
        analyse.write_numbers(gridworld.analyse_gridworld(setup, out_dir), out_dir, gridworld.TABLES)
    else:
        results = run_stage.load_penalty_kick(setup, out_dir)
        analyse.write_numbers(analyse.analyse_penalty_kick(setup, results, robot), out_dir)


def _render(out_dir: Path) -> Path:
    """Stage 3: ``report.md`` and the figures from ``numbers.json`` (read back, so a rerun renders the same)."""
    numbers = analyse.read_numbers(out_dir)
    if numbers["setup"]["env"] == "gridworld":
        text = gridworld.render_gridworld(numbers)
        gridworld.draw_gridworld_figures(numbers, out_dir)
    else:
        text = render.render_penalty_kick(numbers)
        render.draw_penalty_kick_figures(numbers, out_dir)
    report = out_dir / "report.md"
    report.write_text(text)
    return report


def _rerun(out_dir: Path, stage: str, robot: pd.DataFrame | None) -> Path:
    """``stage="analyse"`` or ``"render"`` on a run folder that already holds the earlier stages' output."""
    if stage == "analyse":
        setup = run_stage.read_setup(out_dir)
        _analyse(setup, out_dir, robot)
    return _render(out_dir)
