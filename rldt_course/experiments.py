"""Running agents on environments: episodes, trials and the experiments of section VI.

The paper compares its three agents by running each for 30 *trials* (independent learning
runs from scratch) of 100 or 1500 *episodes* (penalty kicks).  This module runs such trials
and records them as one tidy table, one row per trial x episode::

    algorithm  trial  episode  reward  steps  outcome  final_leg_mm  ball_offset_mm

``trial`` counts from 0 and ``episode`` from 1 (the paper's "from episode 5 to episode 34"
counts from 1).  ``outcome`` is the env's ``info["outcome"]`` (``"goal"``, ``"miss"``,
``"fall"`` for the penalty kick) or, for an env that reports none, ``"terminated"`` /
``"truncated"``.  ``final_leg_mm`` (the foot's shift from the hip when the episode ended) and
``ball_offset_mm`` come from the last ``info`` (NaN where the env has no such thing, as in the
gridworld).  The real robot's recording driver writes the same table.

Trials run in parallel with joblib, and each trial's seeds come from ``(seed, trial)`` through
numpy's ``SeedSequence``, so the numbers do not depend on how many workers ran them.  With an
``out_dir`` every finished trial is written there at once (one CSV per trial); a run that was
interrupted, or where one trial crashed, is resumed by calling ``run_trials`` again with the same
arguments: only the missing trials run.

Results are never silently wrong.  Each trial file gets an integrity record written after it
(``<file>.check``: its row count and SHA-256); a file whose record is missing or does not match
is run again, and the log names it.  An ``out_dir`` is locked while a run uses it, so a second
run on the same folder is told it is in use instead of doing the same work.  Worker processes
exit when the process that started them dies.
"""

from __future__ import annotations

import contextlib
import hashlib
import inspect
import json
import logging
import math
import os
import re
import secrets
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd
from joblib import Parallel, delayed
from tqdm.auto import tqdm

import rldt_course  # noqa: F401  (registers the environments, also in joblib's worker processes)

# The tidy results table, in this column order, with these types.
COLUMNS = ("algorithm", "trial", "episode", "reward", "steps", "outcome", "final_leg_mm", "ball_offset_mm")
DTYPES = {
    "algorithm": object, "trial": np.int64, "episode": np.int64, "reward": np.float64, "steps": np.int64,
    "outcome": object, "final_leg_mm": np.float64, "ball_offset_mm": np.float64,
}
TERMINATED = "terminated"
TRUNCATED = "truncated"

log = logging.getLogger(__name__)


@dataclass
class EpisodeResult:
    """One episode: its undiscounted return, its length, and the env's last info."""

    reward: float
    steps: int
    terminated: bool
    truncated: bool
    info: dict


def run_episode(env: gym.Env, agent, *, seed: int | None = None) -> EpisodeResult:
    """Run one episode of ``agent`` (act / observe) on ``env`` and return its result."""
    observation, info = env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        action = agent.act(observation)
        next_observation, reward, terminated, truncated, info = env.step(action)
        agent.observe(observation, action, reward, next_observation, terminated, truncated)
        total += float(reward)
        steps += 1
        observation = next_observation
        if terminated or truncated:
            return EpisodeResult(total, steps, bool(terminated), bool(truncated), info)


# --- seeds and agents ------------------------------------------------------------------------------


def trial_seeds(seed: int, trial: int) -> tuple[int, int]:
    """The env seed and the agent seed of one trial, drawn from ``(seed, trial)`` by numpy's SeedSequence.

    A trial's seeds depend on nothing else (not on the algorithm, the number of workers or the
    order trials finish in), so trial 7 of seed 0 is the same run however it is scheduled.
    """
    sequence = np.random.SeedSequence(int(seed), spawn_key=(int(trial),))
    env_seed, agent_seed = sequence.generate_state(2)
    return int(env_seed), int(agent_seed)


def max_reward_of(env: gym.Env) -> float | None:
    """The env's maximum one-step reward (``env.unwrapped.max_reward``), or None if it has none."""
    value = getattr(env.unwrapped, "max_reward", None)
    return None if value is None else float(value)


def make_agent(agent, env: gym.Env, seed: int, agent_kwargs: dict | None = None):
    """Build one learner for ``env``.

    Parameters
    ----------
    agent : type or callable
        An agent class built as ``agent(env.observation_space, env.action_space, rmax=..., seed=...,
        **agent_kwargs)``, or a factory ``agent(env, seed, **agent_kwargs)``.
    env : gymnasium.Env
        The environment the agent will learn on.
    seed : int
        The agent's seed.
    agent_kwargs : dict, optional
        Extra constructor arguments.  A class that takes ``rmax`` gets ``env.unwrapped.max_reward``
        unless ``agent_kwargs`` gives ``rmax``.
    """
    kwargs = dict(agent_kwargs or {})
    if isinstance(agent, type):
        if "rmax" not in kwargs and _accepts(agent, "rmax"):
            rmax = max_reward_of(env)
            if rmax is not None:
                kwargs["rmax"] = rmax
        return agent(env.observation_space, env.action_space, seed=seed, **kwargs)
    if callable(agent):
        return agent(env, seed, **kwargs)
    raise TypeError(
        f"agent must be an agent class (RLDT, RMax, QLearning) or a factory f(env, seed), got {agent!r}"
    )


def algorithm_name(agent, env_id: str | None = None, env_kwargs: dict | None = None,
                   agent_kwargs: dict | None = None) -> str:
    """The name results are filed under: the agent's ``name`` ("RL-DT", "R-MAX", "Q-LEARNING").

    A factory without a ``name`` attribute is asked by building one agent on a fresh env (when
    ``env_id`` is given); failing that, the class or function name is used.
    """
    name = getattr(agent, "name", None)
    if isinstance(name, str) and name:
        return name
    if not isinstance(agent, type) and callable(agent) and env_id is not None:
        env = _make_env(env_id, env_kwargs)
        try:
            name = getattr(make_agent(agent, env, 0, agent_kwargs), "name", None)
        finally:
            env.close()
        if isinstance(name, str) and name:
            return name
    return getattr(agent, "__name__", type(agent).__name__)


def _accepts(cls: type, parameter: str) -> bool:
    try:
        parameters = inspect.signature(cls).parameters
    except (TypeError, ValueError):
        return False
    return parameter in parameters or any(p.kind is p.VAR_KEYWORD for p in parameters.values())


def _make_env(env_id: str, env_kwargs: dict | None) -> gym.Env:
    # The passive env checker only re-checks the first reset and step; the envs' own tests run check_env.
    return gym.make(env_id, disable_env_checker=True, **(env_kwargs or {}))


def _check_env_id(env_id: str) -> None:
    if not isinstance(env_id, str):
        raise TypeError(f"env_id must be a registered Gymnasium id such as 'rldt_course/GridWorld-v0', got {env_id!r}")
    try:
        gym.spec(env_id)
    except gym.error.Error as error:
        ours = sorted(name for name in gym.registry if name.startswith("rldt_course/"))
        raise ValueError(f"unknown environment {env_id!r} ({error}); the course's environments are {ours}") from None


# --- the results table ----------------------------------------------------------------------------


def episode_row(algorithm: str, trial: int, episode: int, result: EpisodeResult) -> dict:
    """One row of the results table from an episode's result."""
    info = result.info or {}
    outcome = info.get("outcome")
    if outcome is None:
        outcome = TERMINATED if result.terminated else TRUNCATED
    return {
        "algorithm": algorithm, "trial": int(trial), "episode": int(episode), "reward": float(result.reward),
        "steps": int(result.steps), "outcome": str(outcome),
        "final_leg_mm": float(info.get("foot_shift_mm", math.nan)),
        "ball_offset_mm": float(info.get("ball_offset_mm", math.nan)),
    }


def results_frame(rows) -> pd.DataFrame:
    """Rows (dicts or a DataFrame) as the results table: exactly :data:`COLUMNS`, typed, sorted by
    algorithm (in order of first appearance), trial and episode."""
    frame = pd.DataFrame(rows)
    missing = [c for c in COLUMNS if c not in frame.columns]
    if missing:
        raise ValueError(f"a results table needs the columns {list(COLUMNS)}; missing {missing}")
    frame = frame[list(COLUMNS)].astype(DTYPES)
    # Algorithms stay in the order they first appear (the order they were run in); trials and episodes ascend.
    rank = {name: index for index, name in enumerate(dict.fromkeys(frame["algorithm"]))}
    order = np.lexsort((frame["episode"].to_numpy(), frame["trial"].to_numpy(), frame["algorithm"].map(rank).to_numpy()))
    return frame.iloc[order].reset_index(drop=True)


def load_results(path: str | os.PathLike) -> pd.DataFrame:
    """Read a results table: one CSV file (e.g. a real robot's episode log) or a directory of trial CSVs.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist or a directory holds no trial files.
    ValueError
        If a file does not have the table's columns.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no results at {path}: pass a CSV file or the out_dir a run wrote")
    files = sorted(path.glob("*-trial*.csv")) if path.is_dir() else [path]
    if not files:
        raise FileNotFoundError(f"{path} holds no trial files (*-trial*.csv): run run_trials with out_dir={str(path)!r}")
    frames = []
    for file in files:
        if check_path(file).exists():  # a trial file run_trials wrote: it must match its integrity record
            problem = trial_file_problem(file)
            if problem is not None:
                raise ValueError(f"{file} cannot be trusted: {problem}; run the same run_trials (or reproduce) "
                                 "command again with this out_dir to recompute it")
        frame = pd.read_csv(file, float_precision="round_trip")
        if tuple(frame.columns) != COLUMNS:
            raise ValueError(f"{file} has the columns {list(frame.columns)}; a results table has exactly {list(COLUMNS)}")
        frames.append(frame)
    return results_frame(pd.concat(frames, ignore_index=True))


def _slug(algorithm: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", algorithm.lower()).strip("-") or "agent"


def trial_path(out_dir: str | os.PathLike, algorithm: str, trial: int) -> Path:
    """Where run_trials writes one trial's table: ``out_dir/<algorithm>-trial<NNN>.csv``."""
    return Path(out_dir) / f"{_slug(algorithm)}-trial{int(trial):03d}.csv"


# --- trial files and their integrity records -------------------------------------------------------


def check_path(path: str | os.PathLike) -> Path:
    """The integrity record of a trial file: ``<file>.check`` (JSON: file, rows, sha256)."""
    path = Path(path)
    return path.with_name(path.name + ".check")


def _replace_atomically(path: Path, data: bytes) -> None:
    # Write a temporary file and rename it, so an interrupted write never leaves half a file behind.
    # (Opened with open(), so its mode follows the umask like every other output: 0644, not mkstemp's 0600.)
    temporary = path.with_name(f"{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        with open(temporary, "xb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def _write_atomically(frame: pd.DataFrame, path: Path) -> None:
    """Write one trial's table, then its integrity record (so a record always describes a whole file)."""
    data = frame.to_csv(index=False, lineterminator="\n").encode()
    _replace_atomically(path, data)
    record = {"file": path.name, "rows": int(len(frame)), "sha256": hashlib.sha256(data).hexdigest()}
    _replace_atomically(check_path(path), (json.dumps(record, sort_keys=True) + "\n").encode())


def trial_file_problem(path: str | os.PathLike) -> str | None:
    """Why a trial file cannot be trusted (missing, no integrity record, damaged), or None if it is whole."""
    path = Path(path)
    if not path.is_file():
        return "missing"
    record_path = check_path(path)
    try:
        record = json.loads(record_path.read_text())
        rows, digest = int(record["rows"]), str(record["sha256"])
    except FileNotFoundError:
        return f"it has no integrity record {record_path.name} (the run stopped while writing it, or an older version wrote it)"
    except (OSError, ValueError, KeyError, TypeError) as error:
        return f"its integrity record {record_path.name} is unreadable ({error})"
    data = path.read_bytes()
    if hashlib.sha256(data).hexdigest() != digest:
        return f"its contents do not match its integrity record {record_path.name} (the file was changed or damaged)"
    lines = data.count(b"\n")
    if lines != rows + 1:  # the header and one line per row
        return f"it holds {lines - 1} rows where its integrity record says {rows}"
    return None


def _read_finished_trial(path: Path, algorithm: str, trial: int, n_episodes: int) -> pd.DataFrame | None:
    """A trial file from an earlier run, or None if it is missing or not a whole, matching trial (logged)."""
    problem = trial_file_problem(path)
    if problem == "missing":
        return None
    frame = None
    if problem is None:
        try:
            frame = pd.read_csv(path, float_precision="round_trip")
        except (ValueError, OSError, pd.errors.ParserError) as error:
            problem = f"it cannot be read ({error})"
    if frame is not None:
        if tuple(frame.columns) != COLUMNS or len(frame) != n_episodes:
            problem = f"it holds {len(frame)} episodes with the columns {list(frame.columns)}, not {n_episodes}"
        elif not ((frame["trial"] == trial).all() and (frame["algorithm"] == algorithm).all()):
            problem = f"it does not hold trial {trial} of {algorithm}"
    if problem is not None:
        log.warning("%s: %s; running trial %d of %s again", path, problem, trial, algorithm)
        return None
    return results_frame(frame)


def kept_trials(out_dir: str | os.PathLike) -> int:
    """How many whole trial files (integrity record matching) ``out_dir`` and its subfolders hold."""
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        return 0
    return sum(trial_file_problem(path) is None for path in out_dir.rglob("*-trial*.csv"))


# --- the run folder: made once, locked while in use -----------------------------------------------


class FolderInUseError(RuntimeError):
    """Another run holds the lock of this results folder."""


def prepare_folder(path: str | os.PathLike, what: str = "out_dir") -> Path:
    """Create the results folder ``path`` (and its parents); a ValueError that says why if it cannot be one."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{what} {str(path)!r} exists and is not a folder: give the path of a folder for the results "
                         "(it is created if it does not exist)")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ValueError(f"cannot create the results folder {str(path)!r} ({error.strerror or error}): "
                         f"give another {what}") from None
    return path


@contextlib.contextmanager
def lock_folder(path: str | os.PathLike) -> Iterator[Path]:
    """Hold ``path/.lock`` (an exclusive ``fcntl`` lock) while the block runs; FolderInUseError if another run holds it.

    The lock goes with the process: a run that is killed releases it, so there is no stale lock to
    delete by hand.  (Where ``fcntl`` does not exist, e.g. on Windows, the block runs unlocked.)
    """
    path = prepare_folder(path)
    try:
        import fcntl
    except ImportError:  # pragma: no cover  (not on POSIX)
        yield path
        return
    lock_path = path / ".lock"
    stream = open(lock_path, "a+")
    try:
        try:
            fcntl.flock(stream.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            stream.seek(0)
            holder = stream.read().strip() or "another process"
            raise FolderInUseError(
                f"{path} is in use by another run ({holder}): wait for it to finish, or give another output folder"
            ) from None
        stream.seek(0)
        stream.truncate()
        stream.write(f"pid {os.getpid()}\n")
        stream.flush()
        yield path
    finally:
        stream.close()  # closing releases the lock


# --- worker processes exit with their parent ------------------------------------------------------

_watched_parent: int | None = None


def _exit_with_parent(parent_pid: int | None) -> None:
    """In a worker process started by ``parent_pid``: exit as soon as that process is gone.

    joblib's workers outlive a parent that was killed (SIGKILL gives it no chance to stop them),
    and go on computing trials nobody will read.  A daemon thread notices that the worker was
    handed to another parent and ends the process.  Not started in the parent itself (n_jobs=1)
    or in workers that were never its children (a remote backend such as dask).
    """
    global _watched_parent
    if parent_pid is None or _watched_parent is not None or os.getpid() == parent_pid or os.getppid() != parent_pid:
        return
    _watched_parent = parent_pid

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="rldt-exit-with-parent", daemon=True).start()


def _check_run_record(out_dir: Path, algorithm: str, record: dict) -> None:
    """Refuse to mix trials of different set-ups in one out_dir; remember the set-up of a new run."""
    path = out_dir / f"{_slug(algorithm)}-run.json"
    if path.exists():
        earlier = json.loads(path.read_text())
        if earlier != record:
            changed = sorted(k for k in set(earlier) | set(record) if earlier.get(k) != record.get(k))
            raise ValueError(
                f"{out_dir} holds {algorithm} trials of a different run (differs in {changed}: "
                f"{ {k: earlier.get(k) for k in changed} } there, { {k: record.get(k) for k in changed} } now); "
                "use another out_dir or delete those files to start afresh"
            )
    else:
        path.write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")


def _jsonable(value: Any) -> Any:
    return json.loads(json.dumps(value, sort_keys=True, default=repr))


# --- trials ---------------------------------------------------------------------------------------


def run_trial(agent, env_id: str, *, trial: int, n_episodes: int, seed: int = 0, env_kwargs: dict | None = None,
              agent_kwargs: dict | None = None, algorithm: str | None = None,
              out_path: str | os.PathLike | None = None, parent_pid: int | None = None) -> pd.DataFrame:
    """Run one trial: a fresh agent learning for ``n_episodes`` episodes; returns its rows of the table.

    The env is reset with the trial's env seed before the first episode and then left to its own
    generator; the agent is built with the trial's agent seed (see :func:`trial_seeds`).
    If ``out_path`` is given, the trial's table is written there (atomically, with its integrity
    record) when it finishes.  ``parent_pid``: the process that hands out the trials; a worker
    process it started exits when it dies.
    """
    _exit_with_parent(parent_pid)
    env_seed, agent_seed = trial_seeds(seed, trial)
    algorithm = algorithm or algorithm_name(agent)
    env = _make_env(env_id, env_kwargs)
    try:
        learner = make_agent(agent, env, agent_seed, agent_kwargs)
        rows = []
        for episode in range(1, n_episodes + 1):
            result = run_episode(env, learner, seed=env_seed if episode == 1 else None)
            rows.append(episode_row(algorithm, trial, episode, result))
    except Exception as error:
        if hasattr(error, "add_note"):
            error.add_note(
                f"(in trial {trial} of {algorithm} on {env_id}, seed {seed}; the trials that finished are kept "
                "and a rerun with the same out_dir resumes from them)"
            )
        raise
    finally:
        env.close()
    frame = results_frame(rows)
    if out_path is not None:
        _write_atomically(frame, Path(out_path))
    return frame


def run_trials(
    agent,
    env_id: str,
    *,
    n_trials: int,
    n_episodes: int,
    seed: int = 0,
    env_kwargs: dict | None = None,
    agent_kwargs: dict | None = None,
    out_dir: str | os.PathLike | None = None,
    n_jobs: int = -1,
    algorithm: str | None = None,
    progress: bool = True,
) -> pd.DataFrame:
    """Run ``n_trials`` independent trials of ``n_episodes`` episodes each; return the tidy results table.

    Parameters
    ----------
    agent : type or callable
        An agent class (``RLDT``, ``RMax``, ``QLearning``), built as ``agent(observation_space,
        action_space, rmax=env.unwrapped.max_reward, seed=..., **agent_kwargs)``, or a factory
        ``agent(env, seed, **agent_kwargs)`` returning an object with ``act`` and ``observe``.
    env_id : str
        A registered Gymnasium id, e.g. ``"rldt_course/PenaltyKickTable-v0"``.
    n_trials, n_episodes : int
        How many trials, and how many episodes each (the paper: 30 x 100 and 30 x 1500).
    seed : int
        The experiment's seed; trial ``t`` is seeded from ``(seed, t)`` only.
    env_kwargs : dict, optional
        Passed to ``gymnasium.make`` (e.g. ``{"ball_offset_mm": None}`` for a random ball).
    agent_kwargs : dict, optional
        Passed to the agent (e.g. ``{"known_threshold": 5}`` for R-MAX, or ``{"rmax": 10}``).
    out_dir : path, optional
        Directory for the results: every trial is written there as it finishes
        (``<algorithm>-trial<NNN>.csv``, with its integrity record ``.csv.check``); trials already
        there from an interrupted run with the same set-up are read back instead of run again, and
        damaged ones are run again (the log names them).  The folder is locked while the run uses
        it: a second run on it raises :class:`FolderInUseError`.
    n_jobs : int
        joblib workers (-1: one per core; 1: no worker processes).  Any joblib backend works,
        e.g. ``with joblib.parallel_config(backend="dask"): run_trials(...)``.
    algorithm : str, optional
        The name the rows carry (default: the agent's ``name``, e.g. ``"RL-DT"``).
    progress : bool
        Show a tqdm progress bar (one tick per finished trial; also works in notebooks).

    Returns
    -------
    pandas.DataFrame
        One row per trial x episode with exactly the columns :data:`COLUMNS`, sorted by trial and episode.
    """
    for label, value in (("n_trials", n_trials), ("n_episodes", n_episodes)):
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
            raise ValueError(f"{label}={value!r} must be a positive integer")
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed={seed!r} must be a non-negative integer")
    if not (isinstance(agent, type) or callable(agent)):
        raise TypeError(f"agent must be an agent class (RLDT, RMax, QLearning) or a factory f(env, seed), got {agent!r}")
    _check_env_id(env_id)
    env_kwargs, agent_kwargs = dict(env_kwargs or {}), dict(agent_kwargs or {})
    # A configured agent (a factory with its own constructor arguments, such as R-MAX's M) is run and recorded
    # with them, so trials of another M are never resumed as this one's.
    configured = getattr(agent, "agent_kwargs", None)
    agent_kwargs = {**configured, **agent_kwargs} if isinstance(configured, dict) else agent_kwargs
    algorithm = algorithm or algorithm_name(agent, env_id, env_kwargs, agent_kwargs)

    if out_dir is None:
        return _run_trials(agent, env_id, n_trials, n_episodes, seed, env_kwargs, agent_kwargs, None, n_jobs,
                           algorithm, progress)
    with lock_folder(out_dir) as out_dir:
        return _run_trials(agent, env_id, n_trials, n_episodes, seed, env_kwargs, agent_kwargs, out_dir, n_jobs,
                           algorithm, progress)


def _run_trials(agent, env_id: str, n_trials: int, n_episodes: int, seed: int, env_kwargs: dict, agent_kwargs: dict,
                out_dir: Path | None, n_jobs: int, algorithm: str, progress: bool) -> pd.DataFrame:
    finished: dict[int, pd.DataFrame] = {}
    paths: dict[int, Path | None] = {trial: None for trial in range(n_trials)}
    if out_dir is not None:
        record = _jsonable({"algorithm": algorithm, "env_id": env_id, "env_kwargs": env_kwargs,
                            "agent_kwargs": agent_kwargs, "n_episodes": int(n_episodes), "seed": int(seed)})
        _check_run_record(out_dir, algorithm, record)
        for trial in range(n_trials):
            paths[trial] = trial_path(out_dir, algorithm, trial)
            frame = _read_finished_trial(paths[trial], algorithm, trial, n_episodes)
            if frame is not None:
                finished[trial] = frame

    missing = [trial for trial in range(n_trials) if trial not in finished]
    jobs = (
        delayed(run_trial)(agent, env_id, trial=trial, n_episodes=n_episodes, seed=seed, env_kwargs=env_kwargs,
                           agent_kwargs=agent_kwargs, algorithm=algorithm, out_path=paths[trial],
                           parent_pid=os.getpid())
        for trial in missing
    )
    with tqdm(total=n_trials, initial=len(finished), desc=f"{algorithm} on {env_id}", unit="trial",
              disable=not progress) as bar:
        if missing:
            workers = 1 if len(missing) == 1 else n_jobs
            for frame in Parallel(n_jobs=workers, return_as="generator_unordered")(jobs):
                finished[int(frame["trial"].iloc[0])] = frame
                bar.update()
    return results_frame(pd.concat([finished[trial] for trial in range(n_trials)], ignore_index=True))


def run_comparison(agents: Sequence, env_id: str, **options) -> pd.DataFrame:
    """:func:`run_trials` for each agent (same env, seeds and options); the tables stacked."""
    if isinstance(agents, (str, bytes)) or not isinstance(agents, Sequence) or not agents:
        raise TypeError("agents must be a non-empty list of agent classes or factories, e.g. [RLDT, RMax, QLearning]")
    return results_frame(pd.concat([run_trials(agent, env_id, **options) for agent in agents], ignore_index=True))

