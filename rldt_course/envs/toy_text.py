"""Gymnasium's Taxi and FrozenLake with factored states, for the agents beyond the paper's domains.

RL-DT's trees generalize over the state's features <x_1..x_n>, so they need the state as
features, not as one number: Gymnasium's ``Taxi-v3`` and ``FrozenLake-v1`` observe a flat
``Discrete`` index.  These environments run Gymnasium's own dynamics and observe the same
state as a ``MultiDiscrete`` vector:

- ``rldt_course/FactoredTaxi-v0``: <taxi row, taxi column, passenger location, destination>,
  ``MultiDiscrete([5, 5, 5, 4])`` (passenger location 4: in the taxi); 200 steps per episode;
- ``rldt_course/FactoredFrozenLake-v0``: <row, column>, ``MultiDiscrete([rows, columns])``;
  ``is_slippery=True`` (Gymnasium's default) moves in the intended direction a third of the
  time and to either side otherwise; 100 steps per episode.

Each exposes ``max_reward`` (Rmax, "given to the algorithm ahead of time") like the course's
own environments.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.toy_text.frozen_lake import FrozenLakeEnv
from gymnasium.envs.toy_text.taxi import TaxiEnv


def _check_render_mode(render_mode) -> None:
    if render_mode not in (None, "ansi"):
        raise ValueError(f"render_mode={render_mode!r} is not supported: use None or 'ansi' (text)")


class _FactoredToyText(gym.Env):
    """A Gymnasium toy-text env observed as a factored ``MultiDiscrete`` state (shared by Taxi and FrozenLake)."""

    # Text only: Gymnasium draws these domains' pictures with pygame, which the course does not install.
    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(self, inner: gym.Env, nvec):
        self.inner = inner
        self.render_mode = inner.render_mode
        self.observation_space = spaces.MultiDiscrete(np.asarray(nvec, dtype=np.int64))
        self.action_space = inner.action_space

    def features(self, state: int) -> np.ndarray:
        """The factored observation of the inner env's flat state."""
        raise NotImplementedError

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # The inner env draws from this env's generator, so one seed fixes both.
        self.inner.np_random = self.np_random
        state, info = self.inner.reset(options=options)
        return self.features(int(state)), dict(info)

    def step(self, action):
        state, reward, terminated, truncated, info = self.inner.step(int(action))
        return self.features(int(state)), float(reward), bool(terminated), bool(truncated), dict(info)

    def render(self):
        return self.inner.render()

    def close(self):
        self.inner.close()


class FactoredTaxiEnv(_FactoredToyText):
    """Gymnasium's Taxi (Dietterich's taxi domain) with the state <taxi row, taxi column, passenger, destination>.

    Parameters
    ----------
    render_mode : {None, "ansi"}
        ``"ansi"``: ``render()`` returns the map as text.
    **kwargs
        Gymnasium's Taxi options (``is_rainy``, ``fickle_passenger``).
    """

    max_reward = 20.0  # a successful drop-off

    def __init__(self, render_mode: str | None = None, **kwargs):
        _check_render_mode(render_mode)
        super().__init__(TaxiEnv(render_mode=render_mode, **kwargs), [5, 5, 5, 4])

    def features(self, state: int) -> np.ndarray:
        return np.asarray(list(self.inner.decode(state)), dtype=np.int64)


class FactoredFrozenLakeEnv(_FactoredToyText):
    """Gymnasium's FrozenLake with the state <row, column>: cross the ice to the goal without falling in a hole.

    Parameters
    ----------
    render_mode : {None, "ansi"}
        ``"ansi"``: ``render()`` returns the lake as text.
    map_name : str
        ``"4x4"`` or ``"8x8"``.
    is_slippery : bool
        True: the intended move happens a third of the time, each sideways move a third.
    **kwargs
        Other Gymnasium FrozenLake options (``desc``, ``success_rate``, ``reward_schedule``).
    """

    def __init__(self, render_mode: str | None = None, map_name: str = "4x4", is_slippery: bool = True, **kwargs):
        _check_render_mode(render_mode)
        inner = FrozenLakeEnv(render_mode=render_mode, map_name=map_name, is_slippery=is_slippery, **kwargs)
        super().__init__(inner, [inner.nrow, inner.ncol])
        self.max_reward = float(max(inner.reward_range))

    def features(self, state: int) -> np.ndarray:
        return np.asarray(divmod(state, self.inner.ncol), dtype=np.int64)

    def state_index(self, features) -> int:
        """The inner env's flat state of a <row, column> observation."""
        return int(features[0]) * self.inner.ncol + int(features[1])

    def true_transitions(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The lake's true MDP, indexed like the agents' models (state ``row * columns + column``).

        Returns
        -------
        transitions : numpy.ndarray of shape (S, A, S)
            P(s' | s, a) for transitions that continue the episode.
        rewards : numpy.ndarray of shape (S, A)
            Expected one-step reward.
        terminals : numpy.ndarray of shape (S, A)
            Probability that (s, a) ends the episode (a hole or the goal).
        """
        n_states, n_actions = self.inner.observation_space.n, self.inner.action_space.n
        transitions = np.zeros((n_states, n_actions, n_states))
        rewards = np.zeros((n_states, n_actions))
        terminals = np.zeros((n_states, n_actions))
        for state in range(n_states):
            for action in range(n_actions):
                for probability, next_state, reward, done in self.inner.P[state][action]:
                    rewards[state, action] += probability * reward
                    if done:
                        terminals[state, action] += probability
                    else:
                        transitions[state, action, next_state] += probability
        return transitions, rewards, terminals
