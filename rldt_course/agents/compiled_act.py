"""RL-DT's act as section IV has it, from CHECK-POLICY to the greedy action, in one compiled call.

``RLDT.act`` is Algorithm 1's step in Python: CHECK-POLICY (``check_policy``, a search of the
states the model can reach), the exploration bonus of the least-visited state-actions
(``_least_visited``), COMPUTE-VALUES when the model, the mode or the bonus changed
(``compute_values``, the planner's resumed sweeps) and the greedy action (``greedy_action``).
Each of those is a handful of numpy calls around a compiled call.  On experiment 2's workload
that Python came to some 3-6 us of a step of about 100 us (the two paths alternated in one
process, 12 trials each).

``CompiledAct.act`` does the same steps for the same agent, with the same values, modes and
actions bit for bit, in one compiled call (``_check_and_plan``), or, on an exploiting step whose
values stand, a search-and-choose call (``_check_and_choose``).  Where ``greedy_action`` would
draw among tied actions it leaves the action to ``greedy_action`` and the agent's random
generator, so the draws stay the same.

``RLDT.act`` takes this path only for RL-DT itself in section IV's configuration, with none of
the methods whose work it does replaced (``RLDT._plain_act_path``); the ablations, the options
beyond the paper, subclasses and students' replacements take the Python steps.  Tests run both
paths on the same experiences and compare every action, mode and value.
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sparse

from rldt_course.jit import entry_point, leaf_njit, njit
from rldt_course.planning import MAX_SWEEPS, _breadth_first, _resumed_sweeps

if TYPE_CHECKING:
    from rldt_course.agents.rldt import RLDT


class CompiledAct:
    """The scratch of one agent's compiled act: the search's, the bonus it computes, the Q of the next solve."""

    def __init__(self, n_states: int, n_actions: int) -> None:
        self._seen = np.zeros(n_states, dtype=np.bool_)
        self._visited = np.empty(n_states, dtype=np.int64)
        self._new_bonus = np.zeros((n_states, n_actions), dtype=np.bool_)
        self._next_q = np.empty((n_states, n_actions))
        # The transitions and rewards last found fit for this path (a new model mostly changes one of them).
        self._checked_transitions = self._checked_rewards = None
        # The compiled code of _check_and_plan and _check_and_choose for this agent's argument types, called
        # directly (jit.entry_point: the dispatcher's typing of some thirty arguments cost about 1 us a call), and
        # what those types were found for: the index types of the transitions, the agent's visits.
        self._calls: dict[str, Any] = {}
        self._calls_for: tuple | None = None

    # The compiled code is this process's: a copy (or a pickle of an agent from before it was kept) finds its own,
    # for the arrays it checks again.
    def __getstate__(self) -> dict:
        return _found_afresh(self.__dict__.copy())

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(_found_afresh(state))

    def _call(self, kernel: Any, arguments: tuple) -> Any:
        """``kernel(*arguments)``, through the code found for their types at the first call (``jit.entry_point``)."""
        call = self._calls.get(kernel.__name__)
        if call is None:
            result = kernel(*arguments)  # (the dispatcher: it finds, or compiles, the code)
            self._calls[kernel.__name__] = entry_point(kernel, arguments)
            return result
        return call(*arguments)

    def act(self, agent: RLDT, state: int, was_exploring: bool,
            relative_tolerance: float) -> tuple[bool, int] | None:
        """``agent``'s CHECK-POLICY, exploration bonus, COMPUTE-VALUES (if the model, mode or bonus changed) and
        greedy action from ``state``, with the values, mode and action of ``RLDT.act``'s Python steps, bit for
        bit: ``(exploring, action)``, the action -1 where ``greedy_action`` must choose (a tie to draw from).

        It keeps what those steps keep on the agent (its values, bonus, the model planned and
        CHECK-POLICY's answers).  ``was_exploring``: the agent's mode at its last act.  None, with
        nothing done, for model arrays not of our models' kind.
        """
        arrays = agent._arrays
        if arrays is None:
            arrays = agent.model_arrays()
        transitions, rewards = arrays.transitions, arrays.rewards
        if transitions is not self._checked_transitions:
            if not _plain_transitions(transitions, agent.visits_.shape):
                return None
            self._checked_transitions = transitions
            kinds = (transitions.indptr.dtype, transitions.indices.dtype)
            if self._calls_for is None or self._calls_for[:2] != kinds:
                self._calls, self._calls_for = {}, (*kinds, agent.visits_)
        if agent.visits_ is not self._calls_for[2]:  # (our visits are int64 in C order: another array is typed anew)
            self._calls, self._calls_for = {}, (*self._calls_for[:2], agent.visits_)
        if rewards is not self._checked_rewards:
            if not _plain_rewards(rewards, agent.visits_.shape):
                return None
            self._checked_rewards = rewards
        planner = agent._planner
        model_changed = agent._model_changed and arrays is not agent._planned_arrays
        threshold = agent.explore_threshold * agent.rmax  # (check_policy's)
        if not model_changed and not was_exploring and agent.q_ is planner.returned:
            # The common step without a plan: the values stay unless CHECK-POLICY now explores (then plan below).
            # Its answers are remembered per state while the model stays the same, as _reaches_reward's are.
            searched = agent._reaches_in
            if searched is None or searched[0] is not transitions or searched[1] is not rewards:
                agent._reaches_in = (transitions, rewards, rewards)  # (ours are float64 in C order: as searched)
                agent._reaches_answers = {}
            if agent._reaches_answers.get(state):
                return False, -1  # (greedy_action chooses)
            action = self._call(_check_and_choose, (transitions.indptr, transitions.indices, rewards, state, threshold,
                                                    self._seen, self._visited, planner.returned_rows))
            if action != _EXPLORES:
                agent._reaches_answers[state] = True
                return False, action
        last_bonus = agent._bonus
        if last_bonus is None:
            last_bonus = _NO_BONUS
        elif not (type(last_bonus) is np.ndarray and last_bonus.dtype == np.bool_
                  and last_bonus.shape == agent.visits_.shape and last_bonus.flags.c_contiguous):
            return None
        if agent._largest_of is not rewards:
            agent._largest_reward(rewards, None, 0.0)
        q_is_ours = agent.q_ is planner.returned  # (else greedy_action chooses, on the values as they are)
        rewards_rows, initial, changed, how = planner.prepare(transitions, rewards, agent.gamma, agent.q_,
                                                              arrays.changed_rows, arrays.changed_from)
        q = self._next_q
        exploring, sweeps, action = self._call(_check_and_plan, (
            transitions.indptr, transitions.indices, transitions.data, rewards_rows, state, threshold,
            agent.visits_, self._seen, self._visited, self._new_bonus, last_bonus, model_changed,
            was_exploring, agent._largest, agent.rmax / (1.0 - agent.gamma), agent.gamma, relative_tolerance,
            MAX_SWEEPS, initial, changed, how, q, q_is_ours, *planner.sweep_arrays))
        if sweeps != 0:  # it solved: what compute_values keeps
            tolerance = None
            if sweeps > MAX_SWEEPS:  # (the tolerance not reached, for the error)
                optimistic = self._new_bonus if exploring else None
                tolerance = relative_tolerance * max(1.0, agent._largest_reward(rewards, optimistic,
                                                                               agent.rmax / (1.0 - agent.gamma)))
            last_q = agent.q_
            agent.q_ = planner.finish(transitions, rewards, agent.gamma, rewards_rows, q, sweeps, arrays.changed_rows,
                                     tolerance, MAX_SWEEPS)
            del initial  # (a view of last_q)
            self._next_q = _spare(last_q, q.shape)
            agent._bonus = self._new_bonus.copy() if exploring else None
            agent._planned_arrays = arrays
        return exploring, action


def _spare(last_q: Any, shape: tuple) -> np.ndarray:
    """The array for the next solve's values: ``last_q``, the values the agent held until now, made writeable again
    if nothing else holds it (nobody kept the old ``agent.q_``: only the caller's name, this argument and
    ``getrefcount``'s refer to it); else a new one.  (A new array at every solve cost more than the solve's writes.)"""
    if (type(last_q) is np.ndarray and sys.getrefcount(last_q) <= _ONLY_HERE and last_q.base is None
            and last_q.shape == shape and last_q.dtype == _FLOAT64 and last_q.flags.c_contiguous):
        last_q.setflags(write=True)
        return last_q
    return np.empty(shape)


# sys.getrefcount in _spare of an array that nothing else holds: the caller's name, the argument, getrefcount's own
_ONLY_HERE = 3


def _found_afresh(state: dict) -> dict:
    """``CompiledAct``'s attributes ``state`` with the compiled code it calls and the arrays it checked forgotten."""
    state.update(_calls={}, _calls_for=None, _checked_transitions=None, _checked_rewards=None)
    return state


_NO_BONUS = np.zeros((0, 0), dtype=np.bool_)  # _check_and_plan's last bonus when there is none


# Both compiled without reference counting (leaf_njit): they and the kernels they call allocate nothing, and the
# count numba takes on each of _check_and_plan's twenty-two arrays cost about 1 us a call.
@leaf_njit
def _check_and_plan(indptr, indices, data, rewards, state, threshold, visits, seen, visited, bonus, last_bonus,
                    model_changed, was_exploring, largest, optimism, gamma, relative_tolerance, max_iterations,
                    initial_q, changed, how, q_out, q_is_ours, kept, values, kept_fixed, kept_fixed_value, counters,
                    state_lists, row_lists, first, predecessors, additions):  # pragma: no cover  (compiled)
    """RL-DT's act from ``state`` up to the greedy action, in one call: ``(exploring, sweeps, action)``.

    CHECK-POLICY (``_reaches_reward``: the search, on the rewards in rows, stopped at the first
    reward not below ``threshold``); when exploring, the bonus of ``_least_visited`` into ``bonus``
    (bool (S, A)), compared with ``last_bonus`` ((0, 0): none); and if the model changed
    (``model_changed``), the mode or the bonus, COMPUTE-VALUES: the tolerance of ``compute_values``
    (``largest`` is max |R|, ``relative_tolerance`` RL-DT's) and the sweeps of
    ``ResumedValueIteration.solve`` (the arguments from ``initial_q`` on as ``prepare`` and
    ``sweep_arrays`` give them).  ``sweeps`` is 0 if it did not solve.
    ``action`` is the greedy action on the values solved, or on ``initial_q`` if ``q_is_ours`` (they are the agent's
    Q), where it has no tie; else -1.
    """
    n_states, n_actions = visits.shape
    found = _breadth_first(indptr, indices, state, rewards.reshape((n_states, n_actions)), threshold, seen, visited, 1)
    exploring = found >= 0
    bonus_changed = False
    if exploring:  # every state reachable was visited: the least-visited state-actions among them get the bonus
        fewest = visits[visited[0], 0]
        for i in range(found):
            for a in range(n_actions):
                fewest = min(fewest, visits[visited[i], a])
        bonus[:, :] = False
        for i in range(found):
            for a in range(n_actions):
                bonus[visited[i], a] = visits[visited[i], a] == fewest
        if last_bonus.shape[0] == 0:
            bonus_changed = True
        else:
            for s in range(n_states):
                for a in range(n_actions):
                    if bonus[s, a] != last_bonus[s, a]:
                        bonus_changed = True
    if not (model_changed or exploring != was_exploring or bonus_changed):
        return exploring, 0, _untied_greedy(initial_q, state, n_actions) if q_is_ours else -1
    # compute_values' tolerance: relative to the largest reward of the model planned, the bonus included.
    fixed = bonus.reshape(n_states * n_actions)
    if not exploring:
        fixed = fixed[:0]
        biggest = largest
    elif abs(optimism) >= largest:
        biggest = abs(optimism)
    else:
        biggest = 0.0
        for row in range(fixed.shape[0]):
            value = abs(optimism) if fixed[row] else abs(rewards[row])
            if value != value:  # (a NaN, as numpy's max gives it)
                biggest = value
                break
            biggest = max(biggest, value)
    tolerance = relative_tolerance * (biggest if biggest > 1.0 else 1.0)
    sweeps = _resumed_sweeps(indptr, indices, data, rewards, fixed, optimism, gamma, tolerance, max_iterations,
                             initial_q, changed, how, q_out, kept, values, kept_fixed, kept_fixed_value, counters,
                             state_lists, row_lists, first, predecessors, additions)
    if not 0 < sweeps <= max_iterations:  # (an error for the caller to raise)
        return exploring, sweeps, -1
    return exploring, sweeps, _untied_greedy(q_out.reshape(n_states * n_actions), state, n_actions)


@leaf_njit
def _check_and_choose(indptr, indices, rewards, state, threshold, seen, visited, q):  # pragma: no cover  (compiled)
    """An exploiting act on the model last planned: CHECK-POLICY's search from ``state`` (as ``_check_and_plan``'s),
    then ``_EXPLORES`` if it explores now, else the greedy action on ``q`` (rows) where it has no tie (else -1)."""
    if _breadth_first(indptr, indices, state, rewards, threshold, seen, visited, 1) >= 0:
        return _EXPLORES
    return _untied_greedy(q, state, rewards.shape[1])


@njit
def _untied_greedy(q, state, n_actions):  # pragma: no cover  (compiled)
    """``greedy_action(Q(state, .))`` where it has one action to give, with the same floats (the action within
    1e-9 of the best value); -1 where it would draw among several, or must see a NaN.  (q in rows s * A + a.)"""
    first = state * n_actions
    best = q[first]
    for a in range(n_actions):
        value = q[first + a]
        if value != value:
            return -1
        if value > best:
            best = value
    threshold = best - 1e-9
    chosen = -1
    for a in range(n_actions):
        if q[first + a] >= threshold:
            if chosen >= 0:
                return -1
            chosen = a
    return chosen


_EXPLORES = -2  # _check_and_choose's answer when CHECK-POLICY explores


def _plain_transitions(transitions, shape) -> bool:
    """Whether a model's transitions are of the kind our models hand out, as ``_check_and_plan`` takes them: CSR of
    float64 (S * A, S), for visits of ``shape`` (S, A)."""
    if not isinstance(transitions, sparse.csr_matrix) or transitions.data.dtype != _FLOAT64:
        return False
    n_states, n_actions = shape
    return transitions.shape == (n_states * n_actions, n_states)


def _plain_rewards(rewards, shape) -> bool:
    """Whether a model's rewards are C-ordered float64 (S, A), for visits of ``shape`` (S, A)."""
    return (type(rewards) is np.ndarray and rewards.shape == shape and rewards.dtype == _FLOAT64
            and rewards.flags.c_contiguous)


_FLOAT64 = np.dtype(np.float64)
