# Generated from solutions/ex04_relative_effects.py by `python -m rldt_course.grading generate`:
# in the course repository regenerate it instead of editing it.  Students: this copy is yours;
# replace each `raise NotImplementedError(...)` with your code and grade it with
# `python -m pytest --impl=exercises`.  Hints, one at a time:
# `from rldt_course.grading import hint; hint("<module>.<function>")`.
"""Exercise 4: RL-DT's model of relative effects and eq. 3 (section IV).

RL-DT does not learn where an action takes the agent (x <- 7) but how it changes each state
feature (x <- x + 1): "it is easier to generalize that this relative effect occurs in many
states than the absolute effects".  One tree per state feature i predicts the distribution
P(x_i^r | s, a) of that feature's change from the input <a, s_1, ..., s_n>, and, assuming the
features change independently, eq. 3 multiplies them:

    P(s^r | s, a) = prod_i P(x_i^r | s, a),        s' = s + s^r.

A predicted next state is kept inside the state space: feature i is clipped to
[0, nvec[i] - 1], and changes that clip to the same next state add up.

At the bottom, ``StudentTreeModel`` and ``rldt_with_student_model`` (given) put your eq. 3 into
RL-DT, so an agent plans with your model.  The tests compare your functions with
``rldt_course.models.TreeModel``.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence

import numpy as np
import scipy.sparse as sparse

from rldt_course.agents import RLDT
from rldt_course.models import ModelArrays, TreeModel

# An experience: (state, action, reward, next_state, terminated), states as tuples of ints.
Experience = tuple[tuple[int, ...], int, float, tuple[int, ...], bool]


def relative_effect(state: Sequence[int], next_state: Sequence[int]) -> tuple[int, ...]:
    """The relative change s^r = s' - s, feature by feature.

    Parameters
    ----------
    state, next_state : sequence of int
        <x_1, ..., x_n> before and after the action.

    Returns
    -------
    tuple of int
        E.g. ``relative_effect((2, 3), (3, 3)) == (1, 0)``.
    """
    if len(state) != len(next_state):
        raise ValueError(f"state {tuple(state)} and next state {tuple(next_state)} have different numbers of features")
    # TODO: your code here (replace the raise below).  Stuck? hint('ex04_relative_effects.relative_effect') shows hint 1 of 1.
    raise NotImplementedError("relative_effect() is not written yet: see its docstring, or hint('ex04_relative_effects.relative_effect') shows hint 1 of 1")


def model_training_data(
    experiences: Sequence[Experience], relative: bool = True
) -> tuple[np.ndarray, list[list[int]]]:
    """The supervised-learning data of the feature trees: inputs and, per feature, targets.

    Parameters
    ----------
    experiences : sequence of (state, action, reward, next_state, terminated)
    relative : bool
        True: the targets are the changes x_i' - x_i (RL-DT's model); False: the absolute next
        values x_i' (what a model of absolute effects would learn).

    Returns
    -------
    X : numpy.ndarray of shape (n, 1 + n_features), int
        One row <a, x_1, ..., x_n> per experience.
    targets : list of n_features lists
        ``targets[i][k]`` is feature i's target for experience k.
    """
    if not experiences:
        raise ValueError("no experiences: give at least one (state, action, reward, next_state, terminated)")
    # TODO: your code here (replace the raise below).  Stuck? hint('ex04_relative_effects.model_training_data') shows hint 1 of 2.
    raise NotImplementedError("model_training_data() is not written yet: see its docstring, or hint('ex04_relative_effects.model_training_data') shows hint 1 of 2")


def combine_feature_predictions(
    state: Sequence[int],
    feature_predictions: Sequence[dict[int, float]],
    nvec: Sequence[int],
) -> dict[tuple[int, ...], float]:
    """Eq. 3: the distribution of next states from the per-feature distributions of changes.

    Parameters
    ----------
    state : sequence of int
        The current state <x_1, ..., x_n>.
    feature_predictions : sequence of n dicts
        ``feature_predictions[i]`` maps a change of feature i to its probability P(x_i^r | s, a).
    nvec : sequence of int
        Feature i takes the values 0 .. nvec[i] - 1.

    Returns
    -------
    dict
        Next state (tuple of int) -> probability, the product over features of the change
        probabilities, each next feature value clipped into [0, nvec[i] - 1]; probabilities of
        combinations that reach the same next state are added.  Zero-probability changes are
        left out.
    """
    if len(feature_predictions) != len(state) or len(nvec) != len(state):
        raise ValueError(
            f"state has {len(state)} features but got {len(feature_predictions)} feature predictions "
            f"and {len(nvec)} feature sizes: give one of each per feature"
        )
    # TODO: your code here (replace the raise below).  Stuck? hint('ex04_relative_effects.combine_feature_predictions') shows hint 1 of 3.
    raise NotImplementedError("combine_feature_predictions() is not written yet: see its docstring, or hint('ex04_relative_effects.combine_feature_predictions') shows hint 1 of 3")


def predict_next_states(
    feature_trees: Sequence, state: Sequence[int], action: int, nvec: Sequence[int]
) -> dict[tuple[int, ...], float]:
    """P(s' | s, a) from the feature trees: query each tree on <a, s_1, ..., s_n>, then eq. 3.

    Parameters
    ----------
    feature_trees : sequence of trees
        Tree i predicts the change of feature i: ``tree.predict(x)`` returns ``{change: probability}``.
        A tree without experiences (``tree.n_experiences_ == 0``) predicts no change, ``{0: 1.0}``.
    state : sequence of int
    action : int
    nvec : sequence of int

    Returns
    -------
    dict
        Next state -> probability (see ``combine_feature_predictions``).
    """
    # TODO: your code here (replace the raise below).  Stuck? hint('ex04_relative_effects.predict_next_states') shows hint 1 of 1.
    raise NotImplementedError("predict_next_states() is not written yet: see its docstring, or hint('ex04_relative_effects.predict_next_states') shows hint 1 of 1")


# --------------------------------------------------------------------------------------------
# Given: your eq. 3 inside RL-DT (nothing to write below).
# --------------------------------------------------------------------------------------------
class StudentTreeModel(TreeModel):
    """RL-DT's tree model whose P(s' | s, a) comes from your ``predict_next_states`` (eq. 3).

    The trees are the reference's; only the way their predictions become the model arrays of
    value iteration is yours.
    """

    def to_arrays(self) -> ModelArrays:
        space = self.state_space
        n_states, n_actions = space.n_states, self.n_actions
        rows, columns, probabilities = [], [], []
        rewards = np.zeros((n_states, n_actions))
        terminals = np.zeros((n_states, n_actions))
        for s, features in enumerate(space.all_features()):
            for a in range(n_actions):
                x = (a, *features.tolist())
                end = self.termination_tree_.predict_mean(x) if self.termination_tree_.n_experiences_ else 0.0
                rewards[s, a] = self.reward_tree_.predict_mean(x) if self.reward_tree_.n_experiences_ else 0.0
                terminals[s, a] = end
                for next_state, probability in predict_next_states(self.feature_trees_, features, a, space.nvec).items():
                    rows.append(s * n_actions + a)
                    columns.append(space.index(next_state))
                    probabilities.append(probability * (1.0 - end))  # the continuing part
        transitions = sparse.csr_matrix(
            (probabilities, (rows, columns)), shape=(n_states * n_actions, n_states)
        )
        return ModelArrays(transitions, rewards, terminals)


def rldt_with_student_model(observation_space, action_space, **kwargs) -> RLDT:
    """An RL-DT agent (``rldt_course.agents.RLDT``, same arguments) planning with ``StudentTreeModel``."""
    agent = RLDT(observation_space, action_space, **kwargs)
    agent.model_ = StudentTreeModel(agent.state_space, agent.n_actions, agent.tree_factory)
    return agent
