"""Exercise 10: where RL-DT breaks on the slippery lake, and what repairs it (notebook 10).

On Gymnasium's FrozenLake with slippery ice (``rldt_course/FactoredFrozenLake-v0``,
``is_slippery=True``) a move goes the intended way a third of the time and to either side
otherwise.  RL-DT fails there twice over.

**(a) The exploration rule.**  CHECK-POLICY explores while the model predicts that only rewards
below 40 % of Rmax can be reached.  On slippery ice even the best move next to the goal reaches
it one time in three, so a *correct* model predicts an expected reward of 1/3 at best, below
40 % of Rmax = 1, and RL-DT would explore for ever; it stops only when a leaf of its reward tree
happens to average more than 0.4.  Give it a second way out, as R-MAX has: exploit once the
model is *known*, every state-action of the states the agent has acted in tried ``min_visits``
times.  (States it has never acted in, such as the holes and the goal, where every episode
ends, can never be tried: they must not count.)

1. ``acted_in(visits)``: which states the agent has acted in;
2. ``model_known(visits, min_visits)``: the model is known, from the visit counts alone;
3. ``KnownModelRLDT.check_policy(state)``: explore for the paper's reason, but only while the
   model is not known.

Notebook 10 measures what the rule buys on RL-DT's own model: next to nothing.  That model is
the second problem.

**(b) The model.**  Eq. 3 multiplies one tree per feature, P(row', column') = P(row') P(column'),
as if the row and the column changed independently.  On slippery ice a move changes the row *or*
the column, never both: the product puts probability on diagonal moves and on standing still,
and that error does not shrink with data.  Keep everything else of RL-DT (C4.5 trees over
<a, row, column>, relative effects, leaf distributions as probabilities) and give *one* tree the
whole change as its class, (row' - row, column' - column, ended):

4. ``joint_effect(state, next_state, terminated)``: the class of one experience;
5. ``apply_effects(state, effects, nvec)``: a leaf's distribution of effects as the next states
   (eq. 3 without the product).

``JointEffectModel`` (given) is RL-DT's model built from your two functions, and
``JointEffectRLDT`` (given) plans on it with your exploration rule.  The grade checks the
functions on small cases and runs ``JointEffectRLDT`` on seeded trials of the slippery lake: its
final greedy policy must reach the goal clearly more often than RL-DT's.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sparse

from rldt_course.agents import RLDT
from rldt_course.models import ModelArrays
from rldt_course.trees import C45Tree

MIN_VISITS = 5  # tries of every state-action of a state the agent has acted in, before its model is known


# --- (a) the exploration rule ------------------------------------------------------------------


def acted_in(visits: np.ndarray) -> np.ndarray:
    """Bool (S,): the states with at least one visit to one of their state-actions.

    Parameters
    ----------
    visits : numpy.ndarray of shape (S, A)
        How often each state-action was tried (``agent.visits_``).
    """
    ### HINT: a state has been acted in when its row of visits has a non-zero sum.
    ### BEGIN SOLUTION
    return np.asarray(visits).sum(axis=1) > 0
    ### END SOLUTION


def model_known(visits: np.ndarray, min_visits: int = MIN_VISITS) -> bool:
    """True once every state-action of the states acted in has at least ``min_visits`` visits.

    Parameters
    ----------
    visits : numpy.ndarray of shape (S, A)
        How often each state-action was tried (``agent.visits_``).
    min_visits : int
        The tries each state-action of a state acted in needs.

    Returns
    -------
    bool
        False while no state has been acted in: nothing is known yet.
    """
    ### HINT: look only at the rows of the states acted_in(visits) finds; with none, nothing is known.
    ### BEGIN SOLUTION
    visits = np.asarray(visits)
    rows = acted_in(visits)
    return bool(rows.any() and visits[rows].min() >= min_visits)
    ### END SOLUTION


class KnownModelRLDT(RLDT):
    """RL-DT that exploits once its model is known, whatever rewards the model predicts."""

    name = "RL-DT, known-model rule"

    def __init__(self, observation_space, action_space, *, min_visits: int = MIN_VISITS, **kwargs):
        super().__init__(observation_space, action_space, **kwargs)
        self.min_visits = min_visits

    def check_policy(self, state: int) -> bool:
        """True (explore) for the paper's reason (``RLDT.check_policy``), but only while ``model_known`` is False."""
        ### HINT: super().check_policy(state) is the paper's rule; self.visits_ holds the visit counts.
        ### BEGIN SOLUTION
        return super().check_policy(state) and not model_known(self.visits_, self.min_visits)
        ### END SOLUTION


# --- (b) the model -----------------------------------------------------------------------------


def joint_effect(state, next_state, terminated: bool) -> tuple:
    """The joint effect tree's class of one experience: (x_1' - x_1, .., x_n' - x_n, terminated).

    Parameters
    ----------
    state, next_state : sequence of int
        The features <x_1..x_n> before and after the step.
    terminated : bool
        Whether the step ended the episode.

    Returns
    -------
    tuple
        The relative change of every feature (ints), then ``terminated`` (a bool).
    """
    ### HINT: the relative change of feature i is next_state[i] - state[i]; put them in a tuple and end it with bool(terminated).
    ### BEGIN SOLUTION
    return (*(int(n) - int(s) for s, n in zip(state, next_state)), bool(terminated))
    ### END SOLUTION


def apply_effects(state, effects: dict, nvec) -> tuple[dict, float]:
    """The next states of ``state`` under a distribution of joint effects: eq. 3 without the product.

    Parameters
    ----------
    state : sequence of int
        The features <x_1..x_n>.
    effects : dict
        {(x_1^r, .., x_n^r, ended): probability}, a leaf's distribution of the joint effect tree.
    nvec : sequence of int
        The number of values of each feature: keep x_i + x_i^r inside [0, nvec[i] - 1].

    Returns
    -------
    continuing : dict
        {next state (tuple of int): probability that the step leads there and the episode goes on};
        effects that lead to the same next state add up.
    ends : float
        The probability that the step ends the episode (the effects whose last entry is True).
    """
    ### HINT: for each effect: if its last entry is True, add its probability to `ends`; otherwise clip state[i] + effect[i] into [0, nvec[i] - 1] for every feature and add the probability to that next state.
    ### BEGIN SOLUTION
    continuing: dict = {}
    ends = 0.0
    for effect, probability in effects.items():
        if effect[-1]:
            ends += probability
            continue
        next_state = tuple(min(max(int(x) + int(change), 0), int(n) - 1) for x, change, n in zip(state, effect, nvec))
        continuing[next_state] = continuing.get(next_state, 0.0) + probability
    return continuing, ends
    ### END SOLUTION


class JointEffectModel:
    """RL-DT's model with one C4.5 tree for the joint relative effect of an action, and a reward tree.

    The same model as ``rldt_course.joint_effects.JointTreeModel`` (``RLDT(model="joint-tree")``),
    in plain Python: it predicts each state-action in turn.
    """

    def __init__(self, state_space, n_actions: int):
        self.state_space = state_space
        self.n_actions = n_actions
        self.effect_tree_ = C45Tree()  # class: joint_effect(s, s', ended)
        self.reward_tree_ = C45Tree()  # R(s, a): the leaf's average reward

    def add(self, state, action: int, reward: float, next_state, terminated: bool) -> bool:
        """UPDATE-MODEL with one experience; True if a tree's predictions may have changed (CH)."""
        x = (int(action), *state)
        changed = self.effect_tree_.add(x, joint_effect(state, next_state, terminated))
        return self.reward_tree_.add(x, float(reward)) or changed

    def predict(self, state, action: int) -> tuple[dict, float, float]:
        """({s': P(s' and the episode goes on)}, R(s, a), P(the episode ends)) at one state-action."""
        if self.effect_tree_.n_experiences_ == 0:  # nothing seen yet: no change, the episode goes on
            return {tuple(state): 1.0}, 0.0, 0.0
        x = (int(action), *state)
        continuing, ends = apply_effects(state, self.effect_tree_.predict(x), self.state_space.nvec)
        return continuing, self.reward_tree_.predict_mean(x), ends

    def to_arrays(self) -> ModelArrays:
        """The model of every state-action, as value iteration takes it."""
        n_states, n_actions = self.state_space.n_states, self.n_actions
        rewards, terminals = np.zeros((n_states, n_actions)), np.zeros((n_states, n_actions))
        rows, columns, probabilities = [], [], []
        for s in range(n_states):
            for a in range(n_actions):
                continuing, rewards[s, a], terminals[s, a] = self.predict(self.state_space.unindex(s), a)
                for next_state, probability in continuing.items():
                    rows.append(s * n_actions + a)
                    columns.append(self.state_space.index(next_state))
                    probabilities.append(probability)
        transitions = sparse.csr_matrix((probabilities, (rows, columns)), shape=(n_states * n_actions, n_states))
        return ModelArrays(transitions, rewards, terminals)


class JointEffectRLDT(KnownModelRLDT):
    """RL-DT with your exploration rule (a), planning on the joint effect model (b)."""

    name = "RL-DT, known-model rule, joint effects"

    def __init__(self, observation_space, action_space, **kwargs):
        super().__init__(observation_space, action_space, **kwargs)
        self.model_ = JointEffectModel(self.state_space, self.n_actions)
