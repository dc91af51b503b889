"""Parameter sweeps: a grid of (agent, environment) points from a TOML spec, run through ``run_trials``.

A spec names the agents (class and constructor arguments), the environment or environments
and the size of the run::

    env = "rldt_course/GridWorld-v0"
    trials = 4
    episodes = 30
    seed = 0
    [[agent]]
    name = "RL-DT"
    class = "RLDT"
    [[agent]]
    name = "R-MAX M=3"
    class = "RMax"
    kwargs = { known_threshold = 3 }

Optional keys: ``[[env]]`` tables (``id``, ``kwargs``, ``name``) instead of ``env`` to sweep
environments too; ``baseline`` (the agent the others are tested against, default the first);
``alpha`` (the significance level, default the paper's .0005); ``title``; and a ``[learned]``
table saying when a trial has learned (``reward_at_least``, ``window``, ``share``; default the
env's optimal return where it has one, see :func:`rldt_course.sweep_summary.learned_rule`), which
an ``[[env]]`` table may override with its own ``learned = { ... }``.

Every point (agent x env) runs ``trials`` trials of ``episodes`` episodes with
:func:`rldt_course.experiments.run_trials`, seeded from ``seed`` and the trial number only, so a
sweep gives the same numbers on one core, on many, or on a Dask cluster.  Each point's trials are
written to ``DIR/trials/<point>/`` as they finish, so an interrupted sweep resumes where it
stopped; ``DIR/results.csv`` is the tidy table of all points (``point, trial, episode, reward,
steps``).  :mod:`rldt_course.sweep_summary` turns it into ``summary.md`` and a figure.
"""

from __future__ import annotations

import contextlib
import inspect
import os
import tomllib
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import pandas as pd

from rldt_course.agents import RLDT, QLearning, RMax
from rldt_course.analysis import PAPER_ALPHA
from rldt_course.experiments import _check_env_id, _make_env, _slug, make_agent, run_trials

# The agent classes a spec can name, by their class names.
AGENT_CLASSES = {"RLDT": RLDT, "RMax": RMax, "QLearning": QLearning}
# The columns of DIR/results.csv, in this order.
SWEEP_COLUMNS = ("point", "trial", "episode", "reward", "steps")

_TOP_KEYS = {"env", "trials", "episodes", "seed", "agent", "baseline", "alpha", "title", "learned"}
_AGENT_KEYS = {"name", "class", "kwargs"}
_ENV_KEYS = {"id", "kwargs", "name", "learned"}
_LEARNED_KEYS = {"reward_at_least", "window", "share"}
# Passed by run_trials itself, never by a spec.
_RESERVED_AGENT_KWARGS = {"seed", "observation_space", "action_space"}


class SpecError(ValueError):
    """A sweep spec that cannot run: what is wrong, where, and what to write instead."""


@dataclass(frozen=True)
class AgentSpec:
    """One agent of a sweep: a name for the tables, a class of :data:`AGENT_CLASSES` and its arguments."""

    name: str
    class_name: str
    kwargs: dict = field(default_factory=dict)

    @property
    def agent_class(self) -> type:
        return AGENT_CLASSES[self.class_name]


@dataclass(frozen=True)
class EnvSpec:
    """One environment of a sweep: a registered Gymnasium id, its ``gymnasium.make`` arguments and a name."""

    name: str
    env_id: str
    kwargs: dict = field(default_factory=dict)
    learned: "LearnedRule | None" = None  # this env's own rule, instead of the spec's


@dataclass(frozen=True)
class Point:
    """One point of the grid: an agent on an environment, named as it appears in the ``point`` column."""

    name: str
    agent: AgentSpec
    env: EnvSpec


@dataclass(frozen=True)
class LearnedRule:
    """When a trial has learned (:func:`rldt_course.analysis.learning_episodes`): the first episode
    starting a run of ``window`` episodes of which at least ``share`` earn ``reward_at_least`` or more.
    ``reward_at_least=None``: the env's optimal return (``env.unwrapped.optimal_return()``)."""

    reward_at_least: float | None = None
    window: int = 5
    share: float = 1.0


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, checked sweep: the grid of points and the size of the run."""

    agents: tuple[AgentSpec, ...]
    envs: tuple[EnvSpec, ...]
    trials: int
    episodes: int
    seed: int = 0
    baseline: str = ""
    alpha: float = PAPER_ALPHA
    title: str = "Sweep"
    learned: LearnedRule = LearnedRule()

    @property
    def points(self) -> list[Point]:
        """Every agent on every env; a point is named by its agent, plus ``" on <env>"`` with several envs."""
        several = len(self.envs) > 1
        return [Point(f"{agent.name} on {env.name}" if several else agent.name, agent, env)
                for env in self.envs for agent in self.agents]


# --- reading a spec --------------------------------------------------------------------------------


def load_spec(path: str | os.PathLike) -> SweepSpec:
    """Read and check a TOML sweep spec (see the module's docstring).

    Raises
    ------
    FileNotFoundError
        If there is no file at ``path``.
    SpecError
        If the TOML does not parse, or a key, class, env or argument is wrong: every check runs
        here, before anything is run (each agent is built once on its env).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no sweep spec at {path}: pass a TOML file (see sweeps/ for examples)")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise SpecError(f"{path} is not valid TOML: {error}") from None
    return parse_spec(data, source=str(path))


def parse_spec(data: dict, source: str = "the spec") -> SweepSpec:
    """Check a spec already read from TOML (a dict) and return it as a :class:`SweepSpec`."""
    if not isinstance(data, dict):
        raise SpecError(f"{source}: a sweep spec is a TOML table, got {type(data).__name__}")
    _no_unknown_keys(data, _TOP_KEYS, source)
    trials = _positive_int(data, "trials", source)
    episodes = _positive_int(data, "episodes", source)
    seed = data.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise SpecError(f"{source}: seed = {seed!r} must be a non-negative whole number")

    envs = _parse_envs(data, source)
    agents = _parse_agents(data, source)
    names = [agent.name for agent in agents]
    baseline = data.get("baseline", names[0])
    if baseline not in names:
        raise SpecError(f"{source}: baseline = {baseline!r} is not one of the agents' names {names}")
    alpha = data.get("alpha", PAPER_ALPHA)
    if not isinstance(alpha, (int, float)) or isinstance(alpha, bool) or not 0.0 < alpha < 1.0:
        raise SpecError(f"{source}: alpha = {alpha!r} must be a number in (0, 1), e.g. 0.0005")
    title = data.get("title", "Sweep")
    if not isinstance(title, str):
        raise SpecError(f"{source}: title = {title!r} must be a string")
    spec = SweepSpec(agents=tuple(agents), envs=tuple(envs), trials=trials, episodes=episodes, seed=seed,
                     baseline=baseline, alpha=float(alpha), title=title, learned=_parse_learned(data, source))
    for point in spec.points:
        _check_point(point, source)
    return spec


def _no_unknown_keys(table: dict, allowed: set[str], where: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise SpecError(f"{where}: unknown key{'s' if len(unknown) > 1 else ''} {unknown}; "
                        f"a sweep spec takes {sorted(allowed)} here")


def _positive_int(data: dict, key: str, source: str) -> int:
    if key not in data:
        raise SpecError(f"{source}: {key} is missing; give it as a positive whole number, e.g. {key} = 4")
    value = data[key]
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise SpecError(f"{source}: {key} = {value!r} must be a positive whole number")
    return value


def _kwargs_table(table: dict, where: str) -> dict:
    kwargs = table.get("kwargs", {})
    if not isinstance(kwargs, dict):
        raise SpecError(f"{where}: kwargs = {kwargs!r} must be a table, e.g. kwargs = {{ known_threshold = 3 }}")
    return dict(kwargs)


def _parse_envs(data: dict, source: str) -> list[EnvSpec]:
    value = data.get("env")
    if value is None:
        raise SpecError(f"{source}: no environment; give env = \"rldt_course/GridWorld-v0\" or [[env]] tables "
                        "with id (and optionally kwargs and name)")
    if isinstance(value, str):
        tables = [{"id": value}]
    elif isinstance(value, list) and value and all(isinstance(table, dict) for table in value):
        tables = value
    else:
        raise SpecError(f"{source}: env = {value!r} must be a Gymnasium id (a string) or a list of [[env]] tables")
    envs = []
    for index, table in enumerate(tables, start=1):
        where = f"{source}, [[env]] number {index}"
        _no_unknown_keys(table, _ENV_KEYS, where)
        env_id = table.get("id")
        if not isinstance(env_id, str):
            raise SpecError(f"{where}: id = {env_id!r} must be a registered Gymnasium id, e.g. \"rldt_course/GridWorld-v0\"")
        try:
            _check_env_id(env_id)
        except (TypeError, ValueError) as error:
            raise SpecError(f"{where}: {error}") from None
        name = table.get("name", env_id.split("/")[-1])
        if not isinstance(name, str) or not name:
            raise SpecError(f"{where}: name = {name!r} must be a non-empty string")
        learned = _parse_learned(table, where) if "learned" in table else None
        envs.append(EnvSpec(name, env_id, _kwargs_table(table, where), learned))
    _unique([env.name for env in envs], f"{source}: two [[env]] tables have the name", "give each a different name")
    return envs


def _parse_agents(data: dict, source: str) -> list[AgentSpec]:
    tables = data.get("agent")
    if not isinstance(tables, list) or not tables or not all(isinstance(table, dict) for table in tables):
        raise SpecError(f"{source}: no agents; add [[agent]] tables with name, class (one of "
                        f"{sorted(AGENT_CLASSES)}) and optionally kwargs")
    agents = []
    for index, table in enumerate(tables, start=1):
        where = f"{source}, [[agent]] number {index}"
        _no_unknown_keys(table, _AGENT_KEYS, where)
        name, class_name = table.get("name"), table.get("class")
        if not isinstance(name, str) or not name:
            raise SpecError(f"{where}: name = {name!r} must be a non-empty string (it names the point in the results)")
        where = f"{source}, agent {name!r}"
        if class_name not in AGENT_CLASSES:
            raise SpecError(f"{where}: class = {class_name!r} is not an agent class; use one of {sorted(AGENT_CLASSES)}")
        kwargs = _kwargs_table(table, where)
        parameters = inspect.signature(AGENT_CLASSES[class_name]).parameters
        allowed = {p for p in parameters if p not in _RESERVED_AGENT_KWARGS}
        unknown = sorted(set(kwargs) - allowed)
        if unknown:
            raise SpecError(f"{where}: {class_name} takes no argument{'s' if len(unknown) > 1 else ''} {unknown}; "
                            f"its arguments are {sorted(allowed)}")
        agents.append(AgentSpec(name, class_name, kwargs))
    _unique([agent.name for agent in agents], f"{source}: two [[agent]] tables have the name",
            "give each a different name")
    slugs = [_slug(agent.name) for agent in agents]
    _unique(slugs, f"{source}: two agents' names make the same file name", "make their letters or digits differ")
    return agents


def _parse_learned(data: dict, source: str) -> LearnedRule:
    table = data.get("learned", {})
    where = f"{source}, learned"
    if not isinstance(table, dict):
        raise SpecError(f"{where} must be a table, e.g. learned = {{ reward_at_least = 15, window = 10, share = 0.8 }}")
    _no_unknown_keys(table, _LEARNED_KEYS, where)
    reward = table.get("reward_at_least")
    if reward is not None and (not isinstance(reward, (int, float)) or isinstance(reward, bool)):
        raise SpecError(f"{where}: reward_at_least = {reward!r} must be a number")
    window = table.get("window", LearnedRule.window)
    if not isinstance(window, int) or isinstance(window, bool) or window < 1:
        raise SpecError(f"{where}: window = {window!r} must be a positive whole number of episodes")
    share = table.get("share", LearnedRule.share)
    if not isinstance(share, (int, float)) or isinstance(share, bool) or not 0.0 < share <= 1.0:
        raise SpecError(f"{where}: share = {share!r} must be a number in (0, 1]")
    return LearnedRule(None if reward is None else float(reward), window, float(share))


def _unique(values: list[str], message: str, advice: str) -> None:
    seen = set()
    for value in values:
        if value in seen:
            raise SpecError(f"{message} {value!r}: {advice}")
        seen.add(value)


def _check_point(point: Point, source: str) -> None:
    """Build the point's env and one agent on it, so bad arguments fail now rather than mid-sweep."""
    try:
        env = _make_env(point.env.env_id, point.env.kwargs)
    except Exception as error:  # noqa: BLE001  (any failure of gymnasium.make is the spec's env kwargs)
        raise SpecError(f"{source}, env {point.env.name!r}: gymnasium.make({point.env.env_id!r}, "
                        f"**{point.env.kwargs}) failed: {type(error).__name__}: {error}") from None
    try:
        make_agent(point.agent.agent_class, env, 0, point.agent.kwargs)
    except Exception as error:  # noqa: BLE001
        raise SpecError(f"{source}, agent {point.agent.name!r}: {point.agent.class_name}(**{point.agent.kwargs}) "
                        f"on {point.env.env_id} failed: {type(error).__name__}: {error}") from None
    finally:
        env.close()


# --- running it ------------------------------------------------------------------------------------


def point_dir(out_dir: str | os.PathLike, point: Point) -> Path:
    """Where a point's trials are kept: ``out_dir/trials/<point>/``."""
    return Path(out_dir) / "trials" / _slug(point.name)


@contextlib.contextmanager
def dask_backend(*, scheduler: str | None = None, local_cluster: int | None = None,
                 timeout_s: float = 30.0) -> Iterator[object]:
    """joblib's Dask backend on an existing cluster (``scheduler``) or on a new ``LocalCluster``.

    Inside the ``with`` block, :func:`run_trials` sends its trials to the cluster's workers.  A
    ``LocalCluster`` runs ``local_cluster`` worker processes of one thread each, listening on the
    loopback interface only, and is shut down when the block ends.  ``timeout_s``: how long to wait
    for an existing scheduler to answer.  Yields the Dask client.
    """
    if (scheduler is None) == (local_cluster is None):
        raise ValueError("give exactly one of scheduler (an address such as tcp://127.0.0.1:8786) or local_cluster")
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ImportError("running on a Dask cluster needs dask.distributed: pip install 'rldt-course[cluster]'") from None
    import joblib

    with contextlib.ExitStack() as stack:
        if local_cluster is not None:
            if not isinstance(local_cluster, int) or isinstance(local_cluster, bool) or local_cluster < 1:
                raise ValueError(f"local_cluster={local_cluster!r} must be a positive number of workers")
            cluster = stack.enter_context(LocalCluster(
                n_workers=local_cluster, threads_per_worker=1, processes=True, host="127.0.0.1",
                dashboard_address=None))
            client = stack.enter_context(Client(cluster))
        else:
            try:
                client = stack.enter_context(Client(scheduler, timeout=timeout_s))
            except OSError as error:
                raise ConnectionError(f"no Dask scheduler answered at {scheduler}: {error}; start one with "
                                      "`dask scheduler` and workers with `dask worker ADDRESS`") from None
        stack.enter_context(joblib.parallel_config(backend="dask"))
        # joblib's own Dask backend still uses its older apply_async interface, and says so once per trial.
        stack.enter_context(warnings.catch_warnings())
        warnings.filterwarnings("ignore", message="`apply_async` is deprecated", category=DeprecationWarning)
        yield client


def run_sweep(spec: SweepSpec, out_dir: str | os.PathLike, *, n_jobs: int = 1, progress: bool = True) -> pd.DataFrame:
    """Run every point of ``spec`` (resuming from ``out_dir``) and write ``out_dir/results.csv``.

    Parameters
    ----------
    spec : SweepSpec
        What :func:`load_spec` returns.
    out_dir : path
        The sweep's directory: ``trials/<point>/`` per point, and ``results.csv``.
    n_jobs : int
        joblib workers per point (-1: one per core).  Inside :func:`dask_backend` pass -1: the
        cluster's workers run the trials.
    progress : bool
        tqdm progress bars, one per point.

    Returns
    -------
    pandas.DataFrame
        The table of ``results.csv``: columns :data:`SWEEP_COLUMNS`, points in the spec's order.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    frames = []
    for point in spec.points:
        results = run_trials(point.agent.agent_class, point.env.env_id, n_trials=spec.trials,
                             n_episodes=spec.episodes, seed=spec.seed, env_kwargs=point.env.kwargs,
                             agent_kwargs=point.agent.kwargs, out_dir=point_dir(out_dir, point), n_jobs=n_jobs,
                             algorithm=point.name, progress=progress)
        frames.append(results.rename(columns={"algorithm": "point"})[list(SWEEP_COLUMNS)])
    table = pd.concat(frames, ignore_index=True)
    path = out_dir / "results.csv"
    temporary = path.with_suffix(".csv.tmp")
    table.to_csv(temporary, index=False)
    os.replace(temporary, path)  # never half a results.csv
    return table


def load_sweep_results(out_dir: str | os.PathLike) -> pd.DataFrame:
    """Read ``out_dir/results.csv`` back (exact floats)."""
    path = Path(out_dir) / "results.csv"
    if not path.is_file():
        raise FileNotFoundError(f"no {path}: run the sweep first (python -m rldt_course sweep SPEC --out {out_dir})")
    table = pd.read_csv(path, float_precision="round_trip")
    if tuple(table.columns) != SWEEP_COLUMNS:
        raise ValueError(f"{path} has the columns {list(table.columns)}; a sweep's results have {list(SWEEP_COLUMNS)}")
    return table


def env_of(spec: SweepSpec, point_name: str) -> EnvSpec:
    """The env a point runs on."""
    for point in spec.points:
        if point.name == point_name:
            return point.env
    raise KeyError(f"no point {point_name!r} in the spec; its points are {[p.name for p in spec.points]}")


def make_env(env: EnvSpec) -> gym.Env:
    """A fresh instance of a sweep's env (as the trials make it)."""
    return _make_env(env.env_id, env.kwargs)
