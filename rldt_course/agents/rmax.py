"""R-MAX (Brafman and Tennenholtz), the model-based baseline of section III."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from rldt_course.agents.action_selection import greedy_action
from rldt_course.models import TabularModel
from rldt_course.planning import GAMMA, solve_arrays
from rldt_course.spaces import (
    LastStateIndex, StateSpace, check_action, check_gamma, check_reward, check_rmax, check_table_size, n_actions_of,
)


class RMax:
    """R-MAX: explore unknown state-actions by assuming they give the maximum reward.

    A state-action with fewer than ``known_threshold`` (M) visits is *unknown* and worth
    Rmax / (1 - gamma); value iteration on the known part of the tabular model plus that
    optimism gives the policy.  Values are recomputed as soon as a state-action becomes known.
    The model keeps counting after that, so its estimates of stochastic outcomes (a kick that
    scores 85 % of the time) improve; those updates are planned with at the end of the episode.

    Parameters
    ----------
    observation_space : gymnasium.spaces.Discrete or MultiDiscrete
        The factored discrete state space.
    action_space : gymnasium.spaces.Discrete
        The actions.
    rmax : float
        The maximum one-step reward of the domain (our environments expose it as ``max_reward``).
    known_threshold : int
        M, visits after which a state-action is known.
    gamma : float
        Discount factor for value iteration (section IV: 0.99).
    seed : int, optional
        Seeds tie-breaking between equally valued actions.
    """

    name = "R-MAX"

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        *,
        rmax: float | None = None,
        known_threshold: int = 1,
        gamma: float = GAMMA,
        seed: int | None = None,
    ):
        # The spaces first: on an env the agents cannot learn (a Box space), that is the real problem.
        self.state_space = StateSpace.from_gym(observation_space)
        self._state_index = LastStateIndex(self.state_space)  # each observation indexed once, not three times
        self.n_actions = n_actions_of(action_space)
        check_table_size(self.state_space, self.n_actions, 4, "R-MAX")
        self.rmax = check_rmax(rmax, "R-MAX")
        if isinstance(known_threshold, bool) or not isinstance(known_threshold, (int, np.integer)) or known_threshold < 1:
            raise ValueError(f"known_threshold={known_threshold!r} must be a positive integer (M, visits until known)")
        self.known_threshold = known_threshold
        self.gamma = gamma = check_gamma(gamma)
        self.seed = seed
        self.rng_ = np.random.default_rng(seed)
        self.model_ = TabularModel(self.state_space, self.n_actions, known_threshold)
        self.q_ = np.full((self.state_space.n_states, self.n_actions), self.rmax / (1.0 - gamma))
        self._model_changed = False
        self._estimates_moved = False

    @property
    def visits_(self) -> np.ndarray:
        return self.model_.visits_

    def act(self, observation) -> int:
        """Plan if the model changed, then take argmax_a Q(s, a)."""
        state = self._state_index(observation)
        if self._model_changed:
            self.compute_values()
        return greedy_action(self.q_[state], self.rng_)

    def observe(self, observation, action, reward: float, next_observation, terminated: bool, truncated: bool) -> None:
        """Count the experience in the tabular model."""
        reward = check_reward(reward)
        state = self._state_index(observation)
        next_state = self._state_index(next_observation)
        action = check_action(action, self.n_actions)
        visits = self.model_.count(state, action, reward, next_state, bool(terminated))
        if visits == self.known_threshold:  # R-MAX replans when a state-action becomes known
            self._model_changed = True
        elif visits > self.known_threshold:
            self._estimates_moved = True
        # A known state-action's estimate moved (a kick that scored this time): replan once the
        # episode ends rather than after every step, which would cost a value iteration per step.
        if (terminated or truncated) and self._estimates_moved:
            self._model_changed = True
            self._estimates_moved = False

    def compute_values(self) -> None:
        """Value iteration on the known model, unknown state-actions worth Rmax / (1 - gamma)."""
        # The model's transitions already leave out the chance that the episode ends there.  The
        # unknown state-actions are worth Rmax / (1 - gamma) outright (models.with_optimism),
        # given to value iteration as a mask.  (The model's CSR arrays go to value iteration as they
        # are: to_arrays' scipy matrix would hold the same numbers.)
        indptr, indices, probabilities, rewards = self.model_.planning_arrays()
        self.q_ = solve_arrays(indptr, indices, probabilities, rewards, gamma=self.gamma, initial_q=self.q_,
                               optimistic=~self.model_.known(), optimistic_value=self.rmax / (1.0 - self.gamma))
        self._model_changed = False

    def q_values(self, observation) -> np.ndarray:
        """Q(s, .) for one observation (planning first if the model changed)."""
        if self._model_changed:
            self.compute_values()
        return self.q_[self.state_space.state_index(observation)].copy()
