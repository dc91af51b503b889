"""RL-DT, Reinforcement Learning with Decision Trees: Algorithm 1 of the paper (section IV).

    loop
        a <- argmax_a' Q(s, a')                              act
        execute a, obtain reward r, observe state s'
        increment visits(s, a)                               observe
        (P_M, R_M, CH) <- UPDATE-MODEL(s, a, r, s')          update_model
        exp <- CHECK-POLICY(P_M, R_M)                        check_policy
        if CH: COMPUTE-VALUES(RMax, P_M, R_M, exp)           compute_values
        s <- s'

The model is a ``TreeModel``: C4.5 trees that generalize the *relative* effect of each action
across states (eq. 3).  CHECK-POLICY puts the agent in *exploration* mode while the model
predicts that only rewards below 40 % of the maximum one-step reward can be reached; there the
least-visited state-actions get a reward bonus.  Otherwise the agent *exploits* its model.

In this module the last three steps run at the start of the next ``act``, once the state the
agent acts from is known (at an episode's start that is the reset state); the order of the
steps is Algorithm 1's.
"""

from __future__ import annotations

import operator

import numpy as np
from gymnasium import spaces

from rldt_course.agents.action_selection import greedy_action
from rldt_course.agents.compiled_act import CompiledAct
from rldt_course.jit import njit
from rldt_course.joint_effects import JointTreeModel
from rldt_course.models import ModelArrays, TabularModel, TreeModel
from rldt_course.planning import GAMMA, ResumedValueIteration, RewardSearch, reachable_states
from rldt_course.spaces import (
    LastStateIndex, StateSpace, check_action, check_gamma, check_reward, check_rmax, check_table_size, n_actions_of,
)

EXPLORATION = "exploration"
EXPLOITATION = "exploitation"
# The ablations (notebook 10): which model RL-DT plans on, and how it explores.
TREE_MODEL, TABULAR_MODEL = "tree", "tabular"
# Beyond the paper: one tree for the joint relative change instead of eq. 3's product (joint_effects.py).
JOINT_TREE_MODEL = "joint-tree"
MODELS = (TREE_MODEL, TABULAR_MODEL, JOINT_TREE_MODEL)
TWO_MODE, RMAX_BONUS = "two-mode", "r-max"
# Section IV: explore while the model predicts only rewards below 40 % of Rmax can be reached.
EXPLORE_THRESHOLD = 0.4
# Value iteration stops once no value moves by more than this fraction of the largest reward of the
# planned model: 1e-6 with a goal of +20, 2e-3 while the exploration bonus (Rmax / (1 - gamma) =
# 2000 in the penalty kick) is in the model.  The same relative precision in both modes; a fixed
# absolute tolerance took twice the sweeps in exploration mode for no change in the actions taken.
RELATIVE_TOLERANCE = 1e-6


def model_known(visits: np.ndarray, known_threshold: int) -> bool:
    """True once some state was acted in and every state-action of the states acted in was tried ``known_threshold`` times.

    States never acted in (on FrozenLake the holes and the goal, where every episode ends) do not
    count: they can never be tried.  Beyond the paper: ``RLDT(known_threshold=M)``.
    """
    visits = np.asarray(visits)
    acted_in = visits.sum(axis=1) > 0
    return bool(acted_in.any() and visits[acted_in].min() >= known_threshold)


class RLDT:
    """RL-DT: model-based RL with decision-tree models of relative effects and explicit exploration/exploitation modes.

    Parameters
    ----------
    observation_space : gymnasium.spaces.Discrete or MultiDiscrete
        The factored discrete state space <x_1..x_n>.
    action_space : gymnasium.spaces.Discrete
        The actions.
    rmax : float
        The maximum one-step reward of the domain, "given to the algorithm ahead of time"
        (our environments expose it as ``max_reward``).
    explore_threshold : float
        Section IV: explore while the model predicts only rewards below this fraction of
        ``rmax`` are reachable (0.4).
    gamma : float
        Discount factor for exact value iteration (section IV: 0.99).
    tree_factory : callable, optional
        Makes one empty decision tree for the model (default ``C45Tree``); pass a student's
        tree class to watch it learn.
    seed : int, optional
        Seeds tie-breaking between equally valued actions.
    relative_effects : bool
        True (section IV): the feature trees predict each feature's change.  False, an
        ablation: they predict the next value itself (``TreeModel(relative_effects=False)``).
    model : {"tree", "tabular", "joint-tree"}
        "tree" (section IV): the ``TreeModel``.  "tabular", an ablation: R-MAX's
        ``TabularModel`` (maximum-likelihood counts, no generalization) inside RL-DT's loop.
        "joint-tree", beyond the paper: the ``JointTreeModel``, one tree for the joint relative
        change of all features (and the episode's end) instead of eq. 3's product of one tree per
        feature, for domains where an outcome changes one feature *or* another (the slippery lake).
    known_threshold : int, optional
        None (section IV): CHECK-POLICY alone decides.  M, beyond the paper (notebook 10): stop
        exploring also once the model is *known*, every state-action of the states acted in tried
        M times (``model_known``), as R-MAX's M; for stochastic domains, where the best expected
        reward may stay below 40 % of Rmax however good the model (the slippery lake: 1/3).
    exploration : {"two-mode", "r-max"}
        "two-mode" (section IV): CHECK-POLICY's exploration and exploitation modes.  "r-max",
        an ablation: no modes; as in R-MAX, every state-action never tried (anywhere) gets the
        bonus Rmax / (1 - gamma), always.
    """

    name = "RL-DT"

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        *,
        rmax: float | None = None,
        explore_threshold: float = EXPLORE_THRESHOLD,
        gamma: float = GAMMA,
        tree_factory=None,
        seed: int | None = None,
        relative_effects: bool = True,
        model: str = TREE_MODEL,
        exploration: str = TWO_MODE,
        known_threshold: int | None = None,
    ):
        if model not in MODELS:
            raise ValueError(f"model={model!r}: use {TREE_MODEL!r} (the paper's trees), {TABULAR_MODEL!r} (counts) "
                             f"or {JOINT_TREE_MODEL!r} (one tree for the joint change)")
        if model == JOINT_TREE_MODEL and not relative_effects:
            raise ValueError(f"model={JOINT_TREE_MODEL!r} predicts relative changes only: leave relative_effects=True, "
                             f"or use model={TREE_MODEL!r} for the absolute-effects ablation")
        if exploration not in (TWO_MODE, RMAX_BONUS):
            raise ValueError(f"exploration={exploration!r}: use {TWO_MODE!r} (the paper's modes) or {RMAX_BONUS!r} "
                             "(a bonus on every untried state-action)")
        self.relative_effects = bool(relative_effects)
        self.model = model
        self.exploration = exploration
        # The spaces first: on an env the agents cannot learn (a Box space), that is the real problem.
        self.state_space = StateSpace.from_gym(observation_space)
        self._state_index = LastStateIndex(self.state_space)  # each observation read once, not three times
        self.n_actions = n_actions_of(action_space)
        check_table_size(self.state_space, self.n_actions, 4, "RL-DT")
        self.rmax = check_rmax(rmax, "RL-DT")
        if not (isinstance(explore_threshold, (int, float, np.number)) and 0.0 <= explore_threshold <= 1.0):
            raise ValueError(f"explore_threshold={explore_threshold!r} must be a fraction of rmax in [0, 1] (paper: 0.4)")
        self.explore_threshold = explore_threshold
        if known_threshold is not None and not (isinstance(known_threshold, (int, np.integer))
                                                and not isinstance(known_threshold, bool) and known_threshold >= 1):
            raise ValueError(f"known_threshold={known_threshold!r} must be None (the paper's CHECK-POLICY) or a number "
                             "of visits of at least 1")
        self.known_threshold = known_threshold
        self.gamma = check_gamma(gamma)
        self.tree_factory = tree_factory
        self.seed = seed
        self.rng_ = np.random.default_rng(seed)
        n_states = self.state_space.n_states
        self.visits_ = np.zeros((n_states, self.n_actions), dtype=np.int64)  # Algorithm 1, line 3
        self._plain_visits: np.ndarray | None = None  # visits_ when last found fit for observe's plain path
        if model == TREE_MODEL:
            self.model_ = TreeModel(self.state_space, self.n_actions, tree_factory, relative_effects=relative_effects)
        elif model == JOINT_TREE_MODEL:
            self.model_ = JointTreeModel(self.state_space, self.n_actions, tree_factory)
        else:
            self.model_ = TabularModel(self.state_space, self.n_actions, known_threshold=1)
            self._outcomes: dict[tuple[int, int], tuple] = {}  # the one outcome seen so far per state-action
        self.q_ = np.zeros((n_states, self.n_actions))
        self._planner = ResumedValueIteration(n_states, self.n_actions)  # COMPUTE-VALUES, resumed from its last solve
        self.mode_ = EXPLORATION
        self.mode_history_: list[str] = []  # the mode at each act, for the notebooks
        self._arrays: ModelArrays | None = None
        self._planned_arrays: ModelArrays | None = None  # the model the values were computed on
        self._reachable: dict[int, np.ndarray] = {}  # reachable_states per start state, for one model
        self._reachable_in = None  # the transitions those searches ran on
        self._model_changed = True  # CH: plan before the first action
        self._bonus: np.ndarray | None = None  # which state-actions got the exploration bonus
        self._reaches_answers: dict[int, bool] = {}  # _reaches_reward per start state, for one model
        self._reaches_in: tuple | None = None  # the (transitions, rewards, rewards as searched) of those answers
        self._search = RewardSearch(n_states)  # CHECK-POLICY's search, its scratch space kept
        self._largest, self._largest_of = 0.0, None  # _largest_reward's max |R| and the rewards it is of
        self._compiled_act = CompiledAct(n_states, self.n_actions)  # act's plain path (compiled_act.py)

    # --- Algorithm 1 -----------------------------------------------------------------------------

    def act(self, observation) -> int:
        """Line 5, a <- argmax_a' Q(s, a'), after CHECK-POLICY and COMPUTE-VALUES for this state."""
        state = self._state_index(observation)
        # RL-DT as section IV has it (and nothing of it replaced): the steps below, CHECK-POLICY, COMPUTE-VALUES and
        # the greedy action, in one compiled call (compiled_act.py), with the same values and actions.
        plain = (self._compiled_act.act(self, state, self.mode_ == EXPLORATION, RELATIVE_TOLERANCE)
                 if self._plain_act_path() else None)
        if plain is not None:
            exploring, action = plain
        else:  # the ablations, the options beyond the paper, subclasses and students' replacements
            action = -1
            if self.exploration == TWO_MODE:
                exploring = self.check_policy(state)
                bonus = self._least_visited(state) if exploring else None
            else:  # the ablation: R-MAX's rule, every untried state-action worth Rmax / (1 - gamma)
                bonus = self.visits_ == 0
                # Its "mode" only labels the steps: exploring while the model can still reach an untried one.
                exploring = bool(bonus[self.reachable_states(state)].any())
                bonus = bonus if bonus.any() else None
            mode_changed = (self.mode_ == EXPLORATION) != exploring
            if self.exploration == TWO_MODE:
                bonus_changed = exploring and (self._bonus is None or not np.array_equal(bonus, self._bonus))
            else:
                bonus_changed = (bonus is None) != (self._bonus is None) or (
                    bonus is not None and not np.array_equal(bonus, self._bonus))
            # CH may be set while the model's arrays stayed the same (a tree changed where no
            # state-action's prediction did): then the values are already the values of the model.
            model_changed = self._model_changed and self.model_arrays() is not self._planned_arrays
            if model_changed or mode_changed or bonus_changed:
                self.compute_values(bonus)
        self._model_changed = False
        self.mode_ = EXPLORATION if exploring else EXPLOITATION
        self.mode_history_.append(self.mode_)
        if action >= 0:  # greedy_action's answer where it has no tie to draw from
            return action
        return greedy_action(self.q_[state], self.rng_)

    def _plain_act_path(self) -> bool:
        """Whether act may take its plain path: RL-DT itself in section IV's configuration, with none of the methods
        whose work that path does replaced (on the class, or on the agent: then they are asked instead)."""
        # (Asked at every act: the cheapest tests first; the agent's own attributes against the methods' names in
        # one call, the class's methods as one tuple.)
        return (type(self) is RLDT and self.known_threshold is None and self.exploration == TWO_MODE
                and self.model == TREE_MODEL and type(self.model_) is TreeModel
                and self.__dict__.keys().isdisjoint(_ACT_PATH) and _act_path_methods(RLDT) == _ACT_PATH_METHODS)

    def observe(self, observation, action, reward: float, next_observation, terminated: bool, truncated: bool) -> None:
        """Lines 6-8: count the visit and UPDATE-MODEL with the experience."""
        reward = check_reward(reward)
        state_features, state = self._state_index.features(observation)
        next_features, _ = self._state_index.features(next_observation)
        action = check_action(action, self.n_actions)
        terminated = bool(terminated)
        if self._plain_observe_path():
            # RL-DT as section IV has it: line 7 counted in the same compiled call in which the trees add the
            # experience (TreeModel.add_counted), with the same visits, trees and CH.
            changed = self.model_.add_counted(state_features, action, reward, next_features, terminated, self.visits_,
                                              state)
            if changed is not None:
                if changed:
                    self._arrays = None
                    self._model_changed = True
                return
        self.visits_[state, action] += 1  # line 7
        if self.update_model(state_features, action, reward, next_features, terminated):  # (reward: a float)
            self._model_changed = True

    def _plain_observe_path(self) -> bool:
        """Whether observe may take its plain path: RL-DT's own update_model on the ``TreeModel``, neither replaced
        (on the class or on the agent or model), and visits of int64 (S, A) in C order, as the compiled call counts
        them."""
        visits = self.visits_
        if visits is not self._plain_visits:
            if not (type(visits) is np.ndarray and visits.dtype == np.int64
                    and visits.shape == (self.state_space.n_states, self.n_actions)
                    and visits.flags.c_contiguous and visits.flags.writeable and visits.flags.aligned):
                return False
            self._plain_visits = visits
        model = self.model_
        return (type(self) is RLDT and type(model) is TreeModel and RLDT.update_model is _UPDATE_MODEL
                and TreeModel.add is _TREE_MODEL_ADD and "update_model" not in self.__dict__
                and "add" not in model.__dict__)

    def update_model(self, state, action: int, reward: float, next_state, terminated: bool) -> bool:
        """UPDATE-MODEL: add the experience to the trees; returns CH, whether the model changed."""
        if self.model == TABULAR_MODEL:
            changed = self._add_to_table(state, action, reward, next_state, terminated)
        else:
            changed = self.model_.add(state, action, reward, next_state, terminated)
        if changed:
            self._arrays = None
        return changed

    def check_policy(self, state: int) -> bool:
        """CHECK-POLICY: True (explore) if the model predicts only rewards < 40 % of rmax are reachable from ``state``.

        With ``known_threshold`` set (beyond the paper), only while the model is not yet known either.
        """
        # Explore unless the best reward the model predicts reachable, model_arrays().rewards[
        # reachable_states(state)].max(), is at least the threshold (searched only that far).
        explore = not self._reaches_reward(state, self.explore_threshold * self.rmax)
        if explore and self.known_threshold is not None:  # beyond the paper: a known model is exploited
            explore = not model_known(self.visits_, self.known_threshold)
        return explore

    def compute_values(self, bonus: np.ndarray | None = None) -> None:
        """COMPUTE-VALUES: exact value iteration on the model, with the exploration bonus when exploring.

        In exploration mode the least-visited state-actions (``bonus``, bool (S, A)) get the
        R-MAX bonus: they are valued as if they gave the maximum reward forever
        (``models.with_optimism``, given to value iteration as a mask).  The planner resumes from
        its last solve where the model tells which rows changed (``planning.ResumedValueIteration``):
        the values of full sweeps, bit for bit.  ``q_`` is then the planner's new array, read-only: it is
        the next solve's warm start (``q_values`` gives a copy to change).
        """
        arrays = self.model_arrays()
        optimism = self.rmax / (1.0 - self.gamma)
        optimistic = bonus if bonus is not None and bonus.any() else None
        # The model's transitions already leave out the chance that the episode ends there.
        tolerance = RELATIVE_TOLERANCE * max(1.0, self._largest_reward(arrays.rewards, optimistic, optimism))
        self.q_ = self._planner.solve(arrays.transitions, arrays.rewards, gamma=self.gamma, tolerance=tolerance,
                                      initial_q=self.q_, optimistic=optimistic, optimistic_value=optimism,
                                      changed_rows=arrays.changed_rows, changed_from=arrays.changed_from)
        self._bonus = bonus
        self._planned_arrays = arrays
        self._model_changed = False

    def _add_to_table(self, state, action: int, reward: float, next_state, terminated: bool) -> bool:
        """The tabular ablation's UPDATE-MODEL: CH unless the experience repeats the only outcome seen
        from (s, a), the one case where the maximum-likelihood estimates stay as they were."""
        s, s_next = self.state_space.index(state), self.state_space.index(next_state)
        self.model_.add(s, action, reward, s_next, terminated)
        outcome = (reward, s_next, terminated)
        seen = self._outcomes.setdefault((s, action), outcome)
        if seen is None or seen != outcome or self.model_.visits_[s, action] == 1:
            self._outcomes[(s, action)] = None if self.model_.visits_[s, action] > 1 else outcome
            return True
        return False

    # --- what the steps use ----------------------------------------------------------------------

    def model_arrays(self) -> ModelArrays:
        """P_M, R_M and termination of the learned model for every state-action (rebuilt when CH)."""
        if self._arrays is None:
            self._arrays = self.model_.to_arrays()
        return self._arrays

    def reachable_states(self, state: int) -> np.ndarray:
        """The states the model predicts can be reached from ``state`` (including it), by breadth-first search."""
        transitions = self.model_arrays().transitions
        if transitions is not self._reachable_in:  # a new model: forget the searches on the old one
            self._reachable, self._reachable_in = {}, transitions
        cached = self._reachable.get(state)
        if cached is None:
            cached = self._reachable[state] = reachable_states(transitions, state, self.n_actions)
        return cached

    def _reaches_reward(self, state: int, threshold: float) -> bool:
        """Whether the model predicts a reward of at least ``threshold`` reachable from ``state``.

        ``rewards[reachable_states(state)].max() >= threshold``, CHECK-POLICY's test, answered by a
        search that stops at the first such reward (``planning.RewardSearch``) and remembered per state while
        the model stays the same.  A subclass's own ``reachable_states`` is asked instead.
        """
        arrays = self.model_arrays()
        if type(self).reachable_states is not RLDT.reachable_states:
            return not bool(arrays.rewards[self.reachable_states(state)].max() < threshold)
        transitions, rewards = arrays.transitions, arrays.rewards
        searched = self._reaches_in
        if searched is None or searched[0] is not transitions or searched[1] is not rewards:
            # (The search reads float64 in C order: our models' rewards are, a student's are made so once.)
            searched = self._reaches_in = (transitions, rewards, np.ascontiguousarray(rewards, dtype=np.float64))
            self._reaches_answers = {}
        answer = self._reaches_answers.get(state)
        if answer is None:
            answer = self._search.reaches(transitions, searched[2], state, threshold)
            if not answer:  # the search saw every reachable state: keep them for the exploration bonus
                if transitions is not self._reachable_in:
                    self._reachable, self._reachable_in = {}, transitions
                self._reachable[state] = self._search.reached()
            self._reaches_answers[state] = answer
        return answer

    def _largest_reward(self, rewards: np.ndarray, optimistic: np.ndarray | None, optimism: float) -> float:
        """max |R(s, a)| of the planned model (``optimism`` where ``optimistic``), remembered while the rewards stay the same."""
        if self._largest_of is not rewards:
            if type(rewards) is np.ndarray and rewards.dtype == np.float64 and rewards.flags.c_contiguous:
                largest = _largest_magnitude(rewards.reshape(-1))  # (our models': one compiled pass)
            else:
                largest = float(np.abs(rewards).max(initial=0.0))
            self._largest, self._largest_of = largest, rewards
        if optimistic is None or not optimistic.any():
            return self._largest
        if abs(optimism) >= self._largest:  # the bonus is the largest, whichever rewards it replaced
            return abs(optimism)
        return float(np.abs(np.where(optimistic, optimism, rewards)).max())

    def _least_visited(self, state: int) -> np.ndarray:
        """Bool (S, A): the reachable state-actions with the fewest visits (they get the exploration bonus)."""
        reachable = self.reachable_states(state)
        visits = self.visits_[reachable]
        bonus = np.zeros_like(self.visits_, dtype=bool)
        bonus[reachable] = visits == visits.min()
        return bonus

    def q_values(self, observation) -> np.ndarray:
        """Q(s, .) for one observation, as last computed."""
        return self.q_[self.state_space.state_index(observation)].copy()


@njit
def _largest_magnitude(values):  # pragma: no cover
    """``numpy.abs(values).max(initial=0.0)`` for float64 ``values`` in C order (NaN if one is NaN: the first, as
    numpy's max gives it).

    A float's bits with the sign cleared, read as an integer, order as its magnitude does (IEEE 754), and a NaN's
    lie above infinity's: the largest magnitude is the largest of those integers, a maximum the compiler runs
    several values at a time (a maximum of floats it must take one by one, NaN's rules in order).
    """
    bits = values.view(np.int64)
    largest = 0
    for i in range(bits.shape[0]):
        magnitude = bits[i] & _MAGNITUDE_BITS
        largest = magnitude if magnitude > largest else largest
    if largest > _INFINITY_BITS:  # a NaN
        for value in values:
            if value != value:
                return value
    found = np.empty(1, dtype=np.int64)
    found[0] = largest
    return found.view(np.float64)[0]


_MAGNITUDE_BITS = 0x7FFF_FFFF_FFFF_FFFF  # a float64's bits less its sign
_INFINITY_BITS = 0x7FF0_0000_0000_0000  # infinity's: a NaN's are larger


# The methods whose work act's plain path does: replaced (on the class or an agent), act takes the general path.
_ACT_PATH = ("check_policy", "compute_values", "_least_visited", "model_arrays", "_reaches_reward", "_largest_reward",
             "reachable_states")
_act_path_methods = operator.attrgetter(*_ACT_PATH)
_ACT_PATH_METHODS = _act_path_methods(RLDT)
# The methods whose work observe's plain path does (replaced on the class: observe takes the general path).
_UPDATE_MODEL, _TREE_MODEL_ADD = RLDT.update_model, TreeModel.add
