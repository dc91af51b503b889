"""Factored discrete state spaces: the paper's s = <x_1, ..., x_n> (section III).

The agents work on any environment whose observation space is ``Discrete`` or
``MultiDiscrete`` and whose action space is ``Discrete``.  This module checks those spaces,
turns an observation into its feature vector and a flat state index (for the tabular
models and value iteration), and back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces


@dataclass(frozen=True)
class StateSpace:
    """The factored discrete state space of an MDP: ``n`` features, feature ``i`` in ``[0, nvec[i])``.

    Parameters
    ----------
    nvec : tuple of int
        Number of values of each state feature.
    single : bool
        True when the observation space is a plain ``Discrete`` (one feature, observed as an int).
    start : tuple of int
        The smallest value of each feature as the environment reports it (``Discrete(n, start=k)``).
    """

    nvec: tuple[int, ...]
    single: bool = False
    start: tuple[int, ...] = ()

    @classmethod
    def from_gym(cls, observation_space: spaces.Space) -> "StateSpace":
        """Read a ``Discrete`` or ``MultiDiscrete`` observation space; anything else is a ValueError."""
        if isinstance(observation_space, spaces.Discrete):
            return cls((int(observation_space.n),), single=True, start=(int(observation_space.start),))
        if isinstance(observation_space, spaces.MultiDiscrete):
            nvec = np.asarray(observation_space.nvec)
            if nvec.ndim != 1:
                raise ValueError(
                    f"observation space {observation_space} is a MultiDiscrete of shape {nvec.shape}; "
                    "the agents need a flat vector of state features: flatten it with a wrapper first"
                )
            start = getattr(observation_space, "start", None)
            start = tuple(int(v) for v in start) if start is not None else (0,) * len(nvec)
            return cls(tuple(int(v) for v in nvec), single=False, start=start)
        raise ValueError(
            f"observation space {observation_space} is not Discrete or MultiDiscrete; RL-DT, R-MAX and "
            "Q-learning here need a factored discrete state <x_1..x_n>: discretize it first "
            "(e.g. with a gymnasium ObservationWrapper)"
        )

    @property
    def n_features(self) -> int:
        return len(self.nvec)

    @property
    def n_states(self) -> int:
        return math.prod(self.nvec)  # exact: numpy's int64 product would wrap around for huge spaces

    def features(self, observation) -> tuple[int, ...]:
        """The observation as a tuple of feature values counted from 0; a ValueError if it is outside the space."""
        # What the environments return (an integer array, or an int for Discrete) is checked in
        # plain Python, a few times faster than numpy on a handful of values (every step calls this).
        if type(observation) is np.ndarray and observation.dtype.kind in "iu" and observation.shape == (len(self.nvec),):
            values = observation.tolist()
        elif self.single and type(observation) in (int, np.int64):
            values = [int(observation)]
        else:
            values = None
        if values is not None:
            shifted = tuple(v - s for v, s in zip(values, self.start)) if any(self.start) else tuple(values)
            if all(0 <= v < n for v, n in zip(shifted, self.nvec)):
                return shifted
        values = np.atleast_1d(np.asarray(observation))
        if values.shape != (self.n_features,) or not np.issubdtype(values.dtype, np.integer):
            if values.shape == (self.n_features,) and np.all(np.mod(values, 1) == 0):
                values = values.astype(np.int64)
            else:
                raise ValueError(
                    f"observation {observation!r} does not fit the state space {self.describe()}: "
                    f"expected {self.n_features} integer feature(s)"
                )
        shifted = values.astype(np.int64) - np.asarray(self.start, dtype=np.int64)
        if np.any(shifted < 0) or np.any(shifted >= np.asarray(self.nvec)):
            raise ValueError(
                f"observation {observation!r} is outside the state space {self.describe()}: "
                "pass the observation the environment returned"
            )
        return tuple(int(v) for v in shifted)

    def index(self, features) -> int:
        """Flat state index of a feature tuple (row-major, as ``numpy.ravel_multi_index``)."""
        if len(features) == len(self.nvec):
            index = 0
            for value, n in zip(features, self.nvec):
                if type(value) is not int or not 0 <= value < n:
                    break
                index = index * n + value
            else:
                return index
        return int(np.ravel_multi_index(tuple(features), self.nvec))  # checks, with numpy's errors

    def state_index(self, observation) -> int:
        """``index(features(observation))``: the flat state index of an observation, with the same checks.

        The agents call this two or three times a step, so what the environments return (an
        integer array of the right length inside the space) is indexed in one pass of plain
        Python; anything else goes through ``features`` and ``index`` and their errors.
        """
        if type(observation) is np.ndarray and observation.dtype.kind in "iu" and observation.shape == (len(self.nvec),):
            index = 0
            for value, start, n in zip(observation.tolist(), self.start or (0,) * len(self.nvec), self.nvec):
                value -= start
                if not 0 <= value < n:
                    break
                index = index * n + value
            else:
                return index
        return self.index(self.features(observation))

    def unindex(self, index: int) -> tuple[int, ...]:
        """Feature tuple of a flat state index."""
        return tuple(int(v) for v in np.unravel_index(int(index), self.nvec))

    def all_features(self) -> np.ndarray:
        """Every state's feature vector, shape (n_states, n_features), in index order."""
        grids = np.indices(self.nvec).reshape(self.n_features, -1)
        return grids.T.copy()

    def describe(self) -> str:
        if self.single:
            return f"Discrete({self.nvec[0]}, start={self.start[0]})" if self.start[0] else f"Discrete({self.nvec[0]})"
        return f"MultiDiscrete({list(self.nvec)})"


class LastStateIndex:
    """``state_space.state_index`` that remembers the last read-only observation it indexed.

    An agent indexes each observation two or three times: in ``act``, then in ``observe`` as the
    experience's state, after indexing it as the previous experience's next state.  The
    environments here return read-only arrays that own their data (one per state, shared between
    steps), so the same object seen again is the same state and its index is reused.  A writeable
    observation, or a view of other data (which its owner may change in place), is indexed afresh
    every time.

    Parameters
    ----------
    state_space : StateSpace
        The space the observations are indexed in.
    """

    __slots__ = ("state_space", "_observation", "_index", "_features", "_shape", "_start", "_read")

    # At most this many observations' values are remembered by ``features`` (then it starts again).
    MAX_REMEMBERED = 1 << 16

    def __init__(self, state_space: StateSpace):
        self.state_space = state_space
        self._observation = None
        self._index = -1
        self._features = None  # the remembered observation's features, once asked for
        self._shape = (len(state_space.nvec),)  # what an observation array of the space looks like
        self._start = tuple(state_space.start) if any(state_space.start) else None  # None: counted from 0
        self._read: dict[tuple[int, ...], tuple[tuple[int, ...], int]] = {}  # values -> (features, index)

    def __call__(self, observation) -> int:
        # (Made writeable since, an array that owns its data may have been changed: index it again.)
        if observation is self._observation and not observation.flags.writeable:
            return self._index
        index = self.state_space.state_index(observation)
        if type(observation) is np.ndarray and observation.base is None and not observation.flags.writeable:
            self._observation, self._index, self._features = observation, index, None
        return index

    def features(self, observation) -> tuple[tuple[int, ...], int]:
        """``(state_space.features(observation), its index)``, remembered as the index is (RL-DT's trees take features).

        An integer array of the space's shape (what the environments return) is also looked up by its
        values, which give its features and index whichever array holds them: every step reads a new
        observation, of a state usually seen before.
        """
        if observation is self._observation and self._features is not None and not observation.flags.writeable:
            return self._features, self._index
        # Not remembered (or remembered by ``__call__``, without its features: an episode's first state).
        found = None
        is_array = type(observation) is np.ndarray
        if is_array and observation.dtype.kind in "iu" and observation.shape == self._shape:
            values = tuple(observation.tolist())
            found = self._read.get(values)
            if found is None:
                found = self._read_values(values)
        if found is None:  # anything else goes through state_space.features and index, with their errors
            space = self.state_space
            features = space.features(observation)
            found = features, space.index(features)
        if is_array and observation.base is None and not observation.flags.writeable:
            self._observation, (self._features, self._index) = observation, found
        return found

    def _read_values(self, values: tuple[int, ...]) -> tuple[tuple[int, ...], int] | None:
        """The features and the index of an observation's values, in one pass of plain Python (None: outside the
        space), remembered."""
        features = values if self._start is None else tuple(value - start for value, start in zip(values, self._start))
        index = 0
        for value, n in zip(features, self.state_space.nvec):
            if not 0 <= value < n:
                return None
            index = index * n + value
        if len(self._read) >= self.MAX_REMEMBERED:
            self._read.clear()
        found = self._read[values] = features, index
        return found


# Dense per-state-action tables (values, visits, model rewards) larger than this are refused before
# they are allocated: a space that big needs a different representation, not a MemoryError.
MAX_TABLE_BYTES = 2 * 1024**3


def check_table_size(state_space: StateSpace, n_actions: int, n_tables: int, agent: str) -> None:
    """Refuse a state space whose dense (S, A) tables would not fit, with the estimate in the message."""
    needed = state_space.n_states * n_actions * 8 * n_tables  # float64 / int64 entries
    if needed > MAX_TABLE_BYTES:
        raise ValueError(
            f"{agent} would need about {needed / 1024**3:.3g} GiB for its tables on the state space "
            f"{state_space.describe()} ({state_space.n_states:.3g} states x {n_actions} actions; the limit is "
            f"{MAX_TABLE_BYTES / 1024**3:g} GiB): discretize the observations more coarsely"
        )


def check_rmax(rmax, agent: str) -> float:
    """``rmax`` as a float; a ValueError unless it is a positive finite number."""
    if rmax is None:
        raise ValueError(f"{agent} needs rmax, the maximum one-step reward: pass rmax=env.unwrapped.max_reward")
    try:
        value = float(rmax)
    except (TypeError, ValueError):
        raise ValueError(f"rmax={rmax!r} is not a number: pass the maximum one-step reward, e.g. rmax=20") from None
    if not math.isfinite(value) or value <= 0:
        raise ValueError(
            f"rmax={rmax!r} must be a positive finite number (the maximum one-step reward): {agent}'s "
            "optimism and exploration are measured against it; pass rmax=env.unwrapped.max_reward"
        )
    return value


def check_gamma(gamma, *, allow_one: bool = False) -> float:
    """The discount factor as a float in [0, 1) (or [0, 1] with ``allow_one``); a ValueError otherwise."""
    try:
        value = float(gamma)
    except (TypeError, ValueError):
        raise ValueError(f"gamma={gamma!r} is not a number: pass a discount factor such as 0.99") from None
    upper_ok = value <= 1.0 if allow_one else value < 1.0
    if not (math.isfinite(value) and value >= 0.0 and upper_ok):
        interval = "[0, 1]" if allow_one else "[0, 1): planning values unknown state-actions at rmax / (1 - gamma)"
        raise ValueError(f"gamma={gamma!r} must lie in {interval}; the paper uses 0.99")
    return value


def check_reward(reward) -> float:
    """A reward as a float; a ValueError if it is NaN or infinite (a broken env, not something to learn)."""
    value = float(reward)
    if not math.isfinite(value):
        raise ValueError(f"reward {reward!r} is not a finite number: check the environment's step(); "
                         "the agents learn only from finite rewards")
    return value


def n_actions_of(action_space: spaces.Space) -> int:
    """Number of actions of a ``Discrete`` action space (starting at 0); anything else is a ValueError."""
    if not isinstance(action_space, spaces.Discrete):
        raise ValueError(
            f"action space {action_space} is not Discrete; the agents choose among a finite set of "
            "actions A = {0..n-1}: use a Discrete action space"
        )
    if int(action_space.start) != 0:
        raise ValueError(f"action space {action_space} starts at {action_space.start}; the agents need actions 0..n-1")
    return int(action_space.n)


def check_action(action, n_actions: int) -> int:
    """The action as an int; a ValueError that names the space if it is out of range."""
    if type(action) is int and 0 <= action < n_actions:  # what the agents return (every step comes here)
        return action
    if isinstance(action, (bool, np.bool_)) or not np.issubdtype(np.asarray(action).dtype, np.integer) \
            or np.ndim(action) != 0:
        raise ValueError(f"action {action!r} is not an integer in Discrete({n_actions}): pass one of 0..{n_actions - 1}")
    action = int(action)
    if not 0 <= action < n_actions:
        raise ValueError(f"action {action} is outside Discrete({n_actions}): pass one of 0..{n_actions - 1}")
    return action
