"""Value iteration (eqs. 1 and 2) against a plain reference loop, and its input checks."""

import numpy as np
import pytest
import scipy.sparse as sparse
from hypothesis import given, settings, strategies as st

from rldt_course.planning import value_iteration


def reference_value_iteration(transitions, rewards, gamma, sweeps=3000):
    """Eq. 1 written as the textbook triple loop, run long enough to converge."""
    n_states, n_actions = rewards.shape
    q = np.zeros((n_states, n_actions))
    for _ in range(sweeps):
        new_q = np.zeros_like(q)
        for s in range(n_states):
            for a in range(n_actions):
                future = sum(transitions[s, a, s2] * max(q[s2]) for s2 in range(n_states))
                new_q[s, a] = rewards[s, a] + gamma * future
        if np.max(np.abs(new_q - q)) < 1e-10:
            return new_q
        q = new_q
    return q


def random_mdp(rng, n_states, n_actions, terminal_mass):
    transitions = rng.random((n_states, n_actions, n_states)) * (rng.random((n_states, n_actions, n_states)) < 0.5)
    transitions += 1e-3
    transitions /= transitions.sum(axis=2, keepdims=True)
    transitions *= 1.0 - terminal_mass * rng.random((n_states, n_actions, 1))
    rewards = rng.normal(size=(n_states, n_actions))
    return transitions, rewards


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), n_states=st.integers(1, 6), n_actions=st.integers(1, 3),
       gamma=st.sampled_from([0.0, 0.5, 0.9]), terminal_mass=st.sampled_from([0.0, 0.3]))
def test_value_iteration_matches_reference_loop(seed, n_states, n_actions, gamma, terminal_mass):
    rng = np.random.default_rng(seed)
    transitions, rewards = random_mdp(rng, n_states, n_actions, terminal_mass)
    q, policy = value_iteration(transitions, rewards, gamma=gamma, tolerance=1e-10)
    expected = reference_value_iteration(transitions, rewards, gamma)
    np.testing.assert_allclose(q, expected, atol=1e-6)
    np.testing.assert_array_equal(q[np.arange(n_states), policy], q.max(axis=1))  # eq. 2


def test_dense_and_sparse_forms_agree_at_the_paper_gamma():
    rng = np.random.default_rng(3)
    transitions, rewards = random_mdp(rng, 30, 3, terminal_mass=0.1)
    dense_q, dense_policy = value_iteration(transitions, rewards)
    sparse_q, sparse_policy = value_iteration(sparse.csr_matrix(transitions.reshape(90, 30)), rewards)
    np.testing.assert_allclose(dense_q, sparse_q, atol=1e-8)
    np.testing.assert_array_equal(dense_policy, sparse_policy)
    # The fixed point satisfies eq. 1 with gamma = 0.99.
    values = dense_q.max(axis=1)
    np.testing.assert_allclose(dense_q, rewards + 0.99 * transitions @ values, atol=1e-4)


def test_terminal_transitions_have_no_future():
    # Two states; in state 0 action 0 ends the episode with reward 1, action 1 loops with reward 0.5.
    transitions = np.zeros((2, 2, 2))
    transitions[0, 1, 0] = 1.0
    transitions[1, :, 1] = 1.0
    rewards = np.array([[1.0, 0.5], [0.0, 0.0]])
    q, policy = value_iteration(transitions, rewards, gamma=0.9, tolerance=1e-12)
    assert q[0, 0] == pytest.approx(1.0)
    assert q[0, 1] == pytest.approx(0.5 / (1 - 0.9))  # looping forever beats ending: 5.0
    assert policy[0] == 1


def test_terminals_argument_scales_the_continuing_mass():
    transitions = np.zeros((1, 1, 1))
    transitions[0, 0, 0] = 1.0
    rewards = np.ones((1, 1))
    q, _ = value_iteration(transitions, rewards, np.array([[0.5]]), gamma=0.9, tolerance=1e-12)
    # Q = 1 + 0.9 * 0.5 * Q  =>  Q = 1 / 0.55
    assert q[0, 0] == pytest.approx(1 / 0.55)


def test_warm_start_reaches_the_same_values():
    rng = np.random.default_rng(0)
    transitions, rewards = random_mdp(rng, 20, 2, 0.2)
    cold, _ = value_iteration(transitions, rewards, tolerance=1e-10)
    warm, _ = value_iteration(transitions, rewards, tolerance=1e-10, initial_q=cold + 1.0)
    np.testing.assert_allclose(cold, warm, atol=1e-6)


@pytest.mark.parametrize("bad, message", [
    (dict(transitions=np.ones((2, 2, 3))), "dense transitions must have shape"),
    (dict(transitions=sparse.csr_matrix(np.ones((3, 2)))), "sparse transitions must have shape"),
    (dict(transitions=np.full((2, 2, 2), 0.9)), "sums to 1.8 > 1"),
    (dict(transitions=-np.ones((2, 2, 2)) / 4), "non-negative"),
    (dict(gamma=1.0), "gamma=1.0 is outside"),
    (dict(rewards=np.zeros(4)), "rewards must have shape"),
])
def test_bad_models_get_clear_errors(bad, message):
    arguments = dict(transitions=np.full((2, 2, 2), 0.5), rewards=np.zeros((2, 2)))
    arguments.update(bad)
    gamma = arguments.pop("gamma", 0.99)
    with pytest.raises(ValueError, match=message):
        value_iteration(arguments["transitions"], arguments["rewards"], gamma=gamma)
