"""The total variation distance between a learned model and the true MDP."""

import numpy as np
import pytest
import scipy.sparse as sparse

from rldt_course.envs.toy_text import FactoredFrozenLakeEnv
from rldt_course.model_error import total_variation
from rldt_course.models import ModelArrays


def as_model(transitions, terminals):
    n_states, n_actions = terminals.shape
    return ModelArrays(sparse.csr_matrix(transitions.reshape(n_states * n_actions, n_states)),
                       np.zeros((n_states, n_actions)), terminals)


def test_the_true_model_has_no_error_and_a_disjoint_one_the_most():
    transitions, _, terminals = FactoredFrozenLakeEnv(is_slippery=True).true_transitions()
    assert np.allclose(total_variation(as_model(transitions, terminals), transitions, terminals), 0.0)
    # Everything continues to a state the truth never goes to from there: distance 1.
    wrong = np.zeros_like(transitions)
    wrong[0, 0, 15] = 1.0
    errors = total_variation(as_model(wrong, np.zeros_like(terminals)), transitions, terminals)
    assert errors[0, 0] == pytest.approx(1.0)


def test_an_ending_predicted_where_the_truth_continues_counts():
    transitions = np.array([[[0.0, 1.0]], [[1.0, 0.0]]])  # 2 states, 1 action
    terminals = np.zeros((2, 1))
    model = as_model(np.array([[[0.0, 0.5]], [[1.0, 0.0]]]), np.array([[0.5], [0.0]]))
    np.testing.assert_allclose(total_variation(model, transitions, terminals), [[0.5], [0.0]])


def test_a_model_of_another_size_is_a_clear_error():
    transitions, _, terminals = FactoredFrozenLakeEnv().true_transitions()
    small = as_model(np.zeros((2, 4, 2)), np.zeros((2, 4)))
    with pytest.raises(ValueError, match="same environment"):
        total_variation(small, transitions, terminals)
