"""A learner's history, episode by episode: what it did and what its model believed, for stepping through learning.

The notebooks' sliders (notebooks 2, 5 and 8) show how RL-DT's model and behaviour change over a
trial.  Learning runs once: ``record_trial`` runs one trial exactly as
``rldt_course.experiments.run_trial`` does (the same seeds, so the same episodes and the same rows
of the results table) and keeps, after every episode, the steps the agent took (with its mode at
each one), its visit counts and a *snapshot* of whatever the pictures need from its model.  The
pictures are drawn from the history alone; moving a slider never runs the learner again.

Two snapshots come with the module:

- ``tree_snapshot(feature)``: a copy of the model's tree for one state feature (the Fig. 2 tree
  for the gridworld's change in x);
- ``KickBelief``: the model's predicted chance of a goal when kicking from each leg position of
  a kick table, averaged over the ball's image bins the camera gives there.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd

from rldt_course.envs.penalty_kick import GOAL_REWARD, KICK
from rldt_course.nao.interface import GOAL
from rldt_course.experiments import (
    EpisodeResult, algorithm_name, episode_row, make_agent, results_frame, trial_seeds,
)


@dataclass
class Step:
    """One step of an episode: the state acted from, the action, its reward, and the mode it was chosen in.

    Attributes
    ----------
    observation : tuple of int
        The state the agent acted from.
    action : int
    reward : float
    next_observation : tuple of int
    terminated, truncated : bool
        How the step ended, as the env reported it.
    mode : str or None
        The agent's mode when it chose the action (RL-DT: ``"exploration"`` or ``"exploitation"``);
        None for an agent without modes.
    info : dict
        The env's info after the step.
    """

    observation: tuple[int, ...]
    action: int
    reward: float
    next_observation: tuple[int, ...]
    terminated: bool
    truncated: bool
    mode: str | None
    info: dict


@dataclass
class EpisodeRecord:
    """One episode of a trial and the learner's state at its end.

    Attributes
    ----------
    episode : int
        Counted from 1, as in the results table.
    steps : list of Step
    reset_info : dict
        The env's info after the episode's reset.
    row : dict
        The episode's row of the results table (``experiments.COLUMNS``).
    visits : numpy.ndarray or None
        The agent's ``visits_`` (visits(s, a) of Algorithm 1) after the episode, a copy.
    snapshot : object
        What ``snapshot(agent)`` returned after the episode (None without one).
    """

    episode: int
    steps: list[Step]
    reset_info: dict
    row: dict
    visits: np.ndarray | None
    snapshot: Any = None

    @property
    def path(self) -> list[tuple[int, ...]]:
        """The states of the episode in order: the start, then the state after every step."""
        if not self.steps:
            return []
        return [self.steps[0].observation] + [step.next_observation for step in self.steps]

    @property
    def modes(self) -> list[str | None]:
        """The agent's mode at each step."""
        return [step.mode for step in self.steps]


@dataclass
class LearningHistory:
    """A whole trial: one ``EpisodeRecord`` per episode, and the learner as the last episode left it.

    Attributes
    ----------
    algorithm : str
        The name the rows carry.
    episodes : list of EpisodeRecord
    agent : object
        The learner after the last episode (its learned policy, for running it elsewhere).
    """

    algorithm: str
    episodes: list[EpisodeRecord] = field(default_factory=list)
    agent: Any = None

    def __len__(self) -> int:
        return len(self.episodes)

    def episode(self, number: int) -> EpisodeRecord:
        """The record of episode ``number`` (1 .. len(history))."""
        if isinstance(number, bool) or not isinstance(number, (int, np.integer)) or not 1 <= number <= len(self):
            raise ValueError(f"episode {number!r} is not in this history: pick one of 1..{len(self)}")
        return self.episodes[int(number) - 1]

    def results(self) -> pd.DataFrame:
        """The trial's rows of the results table, as ``run_trial`` returns them."""
        return results_frame([record.row for record in self.episodes])


def _features(observation) -> tuple[int, ...]:
    return tuple(int(v) for v in np.atleast_1d(np.asarray(observation)))


def record_episode(env: gym.Env, agent, *, seed: int | None = None) -> tuple[EpisodeResult, list[Step], dict]:
    """Run one episode (act / observe, as ``experiments.run_episode``) and keep every step."""
    observation, reset_info = env.reset(seed=seed)
    steps: list[Step] = []
    total = 0.0
    while True:
        action = agent.act(observation)
        mode = getattr(agent, "mode_", None)
        next_observation, reward, terminated, truncated, info = env.step(action)
        agent.observe(observation, action, reward, next_observation, terminated, truncated)
        steps.append(Step(_features(observation), int(action), float(reward), _features(next_observation),
                          bool(terminated), bool(truncated), mode, dict(info)))
        total += float(reward)
        observation = next_observation
        if terminated or truncated:
            return EpisodeResult(total, len(steps), bool(terminated), bool(truncated), info), steps, dict(reset_info)


def record_learning(agent, env: gym.Env, n_episodes: int, *, seed: int | None = None, reseed_each_episode: bool = False,
                    snapshot: Callable[[Any], Any] | None = None, algorithm: str | None = None,
                    trial: int = 0) -> LearningHistory:
    """Let ``agent`` learn on ``env`` for ``n_episodes`` episodes and record each one.

    Parameters
    ----------
    agent : object with ``act`` and ``observe``
        The learner (it keeps learning: the history ends with it as trained).
    env : gymnasium.Env
    n_episodes : int
    seed : int, optional
        The seed of the first reset (later episodes continue the env's generator), as ``run_trial``.
    reseed_each_episode : bool
        Reset episode k with ``seed + k - 1`` instead (the notebooks' ``run_episode(env, agent, seed=episode)``).
    snapshot : callable, optional
        ``snapshot(agent)`` after every episode: what the pictures need from the model.  It must
        return a copy, not a view of the agent, since the agent keeps learning.
    algorithm : str, optional
        The name of the rows (default: the agent's ``name``).
    trial : int
        The trial number of the rows.

    Returns
    -------
    LearningHistory
    """
    if isinstance(n_episodes, bool) or not isinstance(n_episodes, (int, np.integer)) or n_episodes < 1:
        raise ValueError(f"n_episodes={n_episodes!r} must be a positive integer")
    if reseed_each_episode and seed is None:
        raise ValueError("reseed_each_episode=True needs a seed: episode k is reset with seed + k - 1")
    name = algorithm or getattr(agent, "name", None) or type(agent).__name__
    history = LearningHistory(str(name), agent=agent)
    for episode in range(1, int(n_episodes) + 1):
        if reseed_each_episode:
            episode_seed = seed + episode - 1
        else:
            episode_seed = seed if episode == 1 else None
        result, steps, reset_info = record_episode(env, agent, seed=episode_seed)
        visits = getattr(agent, "visits_", None)
        history.episodes.append(EpisodeRecord(
            episode, steps, reset_info, episode_row(history.algorithm, trial, episode, result),
            None if visits is None else np.array(visits, copy=True),
            None if snapshot is None else snapshot(agent),
        ))
    return history


def record_trial(agent, env_id: str, *, n_episodes: int, trial: int = 0, seed: int = 0, env_kwargs: dict | None = None,
                 agent_kwargs: dict | None = None, algorithm: str | None = None,
                 snapshot: Callable[[Any], Any] | None = None) -> LearningHistory:
    """One trial of an experiment, recorded: the same episodes as ``experiments.run_trial`` with the same arguments.

    The env is made from ``env_id`` and ``env_kwargs``, reset with the trial's env seed before the
    first episode; the agent is built with the trial's agent seed (``experiments.trial_seeds``),
    so ``record_trial(...).results()`` equals ``run_trial(...)`` row for row.

    Parameters
    ----------
    agent : type or callable
        As in ``run_trial``: an agent class or a factory ``f(env, seed, **agent_kwargs)``.
    env_id : str
    n_episodes, trial, seed : int
    env_kwargs, agent_kwargs : dict, optional
    algorithm : str, optional
    snapshot : callable, optional
        See ``record_learning``.

    Returns
    -------
    LearningHistory
    """
    env_seed, agent_seed = trial_seeds(seed, trial)
    env = gym.make(env_id, disable_env_checker=True, **(env_kwargs or {}))  # as run_trial makes it
    try:
        learner = make_agent(agent, env, agent_seed, agent_kwargs)
        name = algorithm or algorithm_name(agent)
        return record_learning(learner, env, n_episodes, seed=env_seed, snapshot=snapshot, algorithm=name,
                               trial=trial)
    finally:
        env.close()


# --- snapshots ---------------------------------------------------------------------------------------


def tree_snapshot(feature: int = 0) -> Callable[[Any], Any]:
    """A snapshot: a copy of the model's tree for state feature ``feature`` (0: x, the Fig. 2 tree)."""

    def snapshot(agent):
        return copy.deepcopy(agent.model_.feature_trees_[feature])

    return snapshot


@dataclass
class KickBelief:
    """What RL-DT's model predicts about kicking from each leg position of a kick table, at one ball offset.

    Call it as a snapshot (``belief(agent)``): it returns the predicted chance of a goal, one
    number per leg position of ``table`` (NaN before the reward tree has seen anything).  At leg
    position j the camera shows the ball in image bin b with the frequency the table measured
    there, so the prediction is the average of P(reward = +20 | <KICK, b, leg bin j>) over those
    bins.

    Parameters
    ----------
    table : rldt_course.envs.kick_table.KickTable
        The kick table the agent learns on (``env.unwrapped.table``).
    ball_offset_mm : float
        The ball's offset (a calibrated offset of the table).
    """

    table: Any
    ball_offset_mm: float

    def __post_init__(self):
        row = self.table.offset_index(self.ball_offset_mm)
        inputs, weights, legs = [], [], []
        for leg, leg_bin in enumerate(self.table.leg_bins):
            counts = self.table.ball_bins[row, leg]
            if counts.sum() == 0:  # never stood there at this offset: the nearest leg position's view
                seen = np.flatnonzero(self.table.ball_bins[row].sum(axis=1) > 0)
                counts = self.table.ball_bins[row, seen[np.argmin(np.abs(seen - leg))]]
            for ball_bin in np.flatnonzero(counts):
                inputs.append((KICK, int(ball_bin), int(leg_bin)))
                weights.append(float(counts[ball_bin]) / float(counts.sum()))
                legs.append(leg)
        self._inputs = np.array(inputs, dtype=np.int64)
        self._weights = np.array(weights)
        self._legs = np.array(legs)

    @property
    def leg_mm(self) -> np.ndarray:
        """The table's leg positions (foot shift from the hip, mm)."""
        return np.asarray(self.table.foot_shifts_mm, dtype=float)

    def __call__(self, agent) -> np.ndarray:
        tree = agent.model_.reward_tree_
        if tree.n_experiences_ == 0:
            return np.full(len(self.leg_mm), np.nan)
        outcomes, probabilities = tree.predict_many(self._inputs)
        goal = np.flatnonzero(np.isclose(np.asarray(outcomes, dtype=float), GOAL_REWARD))
        p_goal = probabilities[:, goal[0]] if goal.size else np.zeros(len(self._inputs))
        return np.bincount(self._legs, weights=self._weights * p_goal, minlength=len(self.leg_mm))


def kicks_tried(history: LearningHistory, up_to_episode: int, leg_mm: Sequence[float]) -> pd.DataFrame:
    """How often the agent kicked from each leg position in episodes 1..``up_to_episode``, and how often it scored.

    Returns
    -------
    pandas.DataFrame
        Indexed by ``leg_mm``, columns ``kicks`` and ``goals``.
    """
    leg_mm = np.asarray(leg_mm, dtype=float)
    kicks, goals = np.zeros(len(leg_mm), dtype=int), np.zeros(len(leg_mm), dtype=int)
    for record in history.episodes[:history.episode(up_to_episode).episode]:
        for step in record.steps:
            if step.action == KICK:
                leg = int(np.argmin(np.abs(leg_mm - float(step.info["foot_shift_mm"]))))
                kicks[leg] += 1
                goals[leg] += step.info.get("outcome") == GOAL
    return pd.DataFrame({"kicks": kicks, "goals": goals}, index=pd.Index(leg_mm, name="leg_mm"))


def leg_path_mm(record: EpisodeRecord) -> list[float]:
    """The leg positions (foot shift, mm) an episode of the penalty kick went through, from its start."""
    return [float(record.reset_info["foot_shift_mm"])] + [float(step.info["foot_shift_mm"]) for step in record.steps]
