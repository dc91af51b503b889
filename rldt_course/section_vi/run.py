"""Stage 1, run: the experiments of section VI, their results kept on disk.

Each experiment is :func:`rldt_course.experiments.run_trials` per agent, one CSV per trial in its
own folder of the output directory, so an interrupted run resumes where it stopped:

- ``experiment1/``: the ball 30 mm left, the three agents (Fig. 5, the final policies);
- ``experiment1_m_sweep/``: experiment 1 again for R-MAX alone, once per M of the sweep;
- ``experiment2/``: a random ball from the scoreable offsets (Figs. 6 and 7).

``run.json`` records the set-up (:class:`RunSetup`) so the later stages can be rerun alone.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import pandas as pd

from rldt_course.experiments import load_results, results_frame, run_trials
from rldt_course.section_vi import config
from rldt_course.section_vi.config import PAPER, Sizes

TABLE_ENV_ID = config.ENVIRONMENTS["table"]
FOLDERS = {"experiment_1": "experiment1", "m_sweep": "experiment1_m_sweep", "experiment_2": "experiment2"}


@dataclass(frozen=True)
class RunSetup:
    """What one ``reproduce`` run is: the env, the sizes, the seed, the tables and R-MAX's M."""

    env: str
    env_id: str
    quick: bool
    sizes: Sizes
    seed: int
    command: str
    random_table: str  # the kick table of experiment 2: a shipped table's name or an absolute path
    fixed_table: str  # the kick table of experiment 1
    random_env_kwargs: dict
    fixed_env_kwargs: dict
    known_threshold: int = config.RMAX_KNOWN_THRESHOLD
    m_sweep: tuple = config.M_SWEEP

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2, sort_keys=True) + "\n"

    @classmethod
    def from_json(cls, text: str) -> "RunSetup":
        fields = json.loads(text)
        return cls(**{**fields, "sizes": Sizes(**fields["sizes"]), "m_sweep": tuple(fields["m_sweep"])})


def setup_run(env: str, sizes: Sizes, *, quick: bool, seed: int, command: str, kick_table=None,
              fixed_ball_table=None) -> RunSetup:
    """The set-up of a penalty-kick run: which tables the two experiments sample and how the envs are made.

    The shipped tables go by name (a run folder then resumes from any checkout), others by absolute
    path.  Given alone, ``kick_table`` serves both experiments.
    """
    from rldt_course.envs.kick_table import kick_table_path, load_kick_table

    random_path = kick_table_path(kick_table).resolve()
    load_kick_table(random_path)  # a clear FileNotFoundError if it is missing
    if fixed_ball_table is not None:
        fixed = str(kick_table_path(fixed_ball_table).resolve())
    else:
        fixed = str(random_path) if kick_table is not None else config.EXPERIMENT_1_TABLE
    load_kick_table(fixed).offset_index(PAPER["fixed_ball_mm"])  # a ValueError naming its grid if 30 mm is not on it
    random = str(random_path) if kick_table is not None else config.EXPERIMENT_2_TABLE
    if env == "table":
        # The workers load the tables from their names or paths (cheap), and those are what the run records.
        random_kwargs = {"table": random} if kick_table is not None else {}
        fixed_kwargs = {"table": fixed}
    else:
        # The PyBullet Nao kicks for itself: experiment 1 places its ball without noise instead.
        random_kwargs, fixed_kwargs = {}, {"ball_jitter_mm": 0.0}
    return RunSetup(env=env, env_id=config.ENVIRONMENTS[env], quick=quick, sizes=sizes, seed=seed, command=command,
                    random_table=random, fixed_table=fixed, random_env_kwargs=random_kwargs,
                    fixed_env_kwargs=fixed_kwargs)


def write_setup(setup: RunSetup, out_dir: Path) -> None:
    (Path(out_dir) / "run.json").write_text(setup.to_json())


def read_setup(out_dir: Path) -> RunSetup:
    path = Path(out_dir) / "run.json"
    if not path.is_file():
        raise FileNotFoundError(f"{out_dir} holds no run.json: run the experiments first (--stage all or run)")
    return RunSetup.from_json(path.read_text())


def check_kick_tables(out_dir: Path, *tables: str) -> None:
    """Refuse to resume trials that were run on different kick tables (e.g. before a recalibration)."""
    from rldt_course.envs.kick_table import kick_table_path

    paths = [kick_table_path(table) for table in tables]
    digests = [hashlib.sha256(path.read_bytes()).hexdigest() for path in paths]
    digest = digests[0] if len(set(digests)) == 1 else hashlib.sha256(" ".join(digests).encode()).hexdigest()
    record = Path(out_dir) / "kick_table.sha256"
    if record.exists() and record.read_text().strip() != digest:
        raise ValueError(
            f"{out_dir} holds results made with another kick table than "
            f"{' and '.join(str(path) for path in dict.fromkeys(paths))}; "
            "use another --out directory, or delete the old one to rerun on this table"
        )
    record.write_text(digest + "\n")


def run_agents(agents, env_id: str, *, timings: dict | None = None, timing_name: str = "", **options) -> pd.DataFrame:
    """:func:`run_trials` for each agent, the tables stacked; each agent's seconds go to ``timings[timing_name]``."""
    frames, seconds = [], {}
    for agent in agents:
        started = time.perf_counter()
        frames.append(run_trials(agent, env_id, **options))
        seconds[agent.name] = round(time.perf_counter() - started, 2)
    seconds["total"] = round(sum(seconds.values()), 2)
    if timings is not None:
        timings[timing_name] = seconds
    return results_frame(pd.concat(frames, ignore_index=True))


def run_experiment_1(n_trials: int, n_episodes: int, *, env_id: str = TABLE_ENV_ID,
                     env_kwargs: dict | None = None, agents=None, **options) -> pd.DataFrame:
    """Experiment 1: the ball 30 mm left, on the fixed-ball table unless ``env_kwargs`` says otherwise.

    ``options`` go to :func:`run_trials` (``seed``, ``n_jobs``, ``out_dir``, ``progress``) or to
    :func:`run_agents` (``timings``, ``timing_name``).
    """
    kwargs = {"table": config.EXPERIMENT_1_TABLE} if env_kwargs is None else dict(env_kwargs)
    return run_agents(agents or config.agents(), env_id, n_trials=n_trials, n_episodes=n_episodes,
                      env_kwargs={**kwargs, "ball_offset_mm": PAPER["fixed_ball_mm"]}, **options)


def run_m_sweep(n_trials: int, n_episodes: int, *, values=config.M_SWEEP, **options) -> pd.DataFrame:
    """Experiment 1 for R-MAX alone, once per M in ``values`` (results filed as "R-MAX (M = k)")."""
    return run_experiment_1(n_trials, n_episodes, agents=config.m_sweep_agents(values), **options)


def run_experiment_2(n_trials: int, n_episodes: int, *, env_id: str = TABLE_ENV_ID, env_kwargs: dict | None = None,
                     agents=None, **options) -> pd.DataFrame:
    """Experiment 2: a random ball from the scoreable offsets of the big table (or ``env_kwargs``' table)."""
    kwargs = dict(env_kwargs or {})
    return run_agents(agents or config.agents(), env_id, n_trials=n_trials, n_episodes=n_episodes,
                      env_kwargs={**kwargs, "ball_offset_mm": None}, **options)


def run_penalty_kick(setup: RunSetup, out_dir: Path, *, n_jobs: int = -1, progress: bool = True) -> dict:
    """Run experiment 1, the M sweep and experiment 2 into ``out_dir``; returns their timings (seconds)."""
    out_dir = Path(out_dir)
    check_kick_tables(out_dir, setup.random_table, setup.fixed_table)
    write_setup(setup, out_dir)
    sizes, timings = setup.sizes, {}
    options = {"seed": setup.seed, "n_jobs": n_jobs, "progress": progress, "env_id": setup.env_id, "timings": timings}
    agents = config.agents(setup.known_threshold)
    run_experiment_1(sizes.trials, sizes.episodes_fixed, env_kwargs=setup.fixed_env_kwargs, agents=agents,
                     out_dir=out_dir / FOLDERS["experiment_1"], timing_name="experiment_1", **options)
    run_m_sweep(sizes.trials, sizes.episodes_fixed, values=setup.m_sweep, env_kwargs=setup.fixed_env_kwargs,
                out_dir=out_dir / FOLDERS["m_sweep"], timing_name="m_sweep", **options)
    run_experiment_2(sizes.trials, sizes.episodes_random, env_kwargs=setup.random_env_kwargs, agents=agents,
                     out_dir=out_dir / FOLDERS["experiment_2"], timing_name="experiment_2", **options)
    return timings


def load_penalty_kick(setup: RunSetup, out_dir: Path) -> dict[str, pd.DataFrame]:
    """The results of a run, read back from ``out_dir``: this set-up's agents and trials only."""
    names = {"experiment_1": [a.name for a in config.agents(setup.known_threshold)],
             "m_sweep": [a.name for a in config.m_sweep_agents(setup.m_sweep)]}
    names["experiment_2"] = names["experiment_1"]
    results = {}
    for key, folder in FOLDERS.items():
        frame = load_results(Path(out_dir) / folder)
        frame = frame[frame["trial"] < setup.sizes.trials]
        missing = sorted(set(names[key]) - set(frame["algorithm"]))
        if missing:
            raise FileNotFoundError(f"{out_dir / folder} holds no results of {missing}: run the experiments first")
        # In the order the agents run in (the figures' legends follow it).
        results[key] = results_frame(pd.concat([frame[frame["algorithm"] == name] for name in names[key]]))
    return results
