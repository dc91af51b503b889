"""Exercise 1 (value iteration, eqs. 1-2), graded against rldt_course.planning on random MDPs and the gridworld."""

import numpy as np
import pytest
from exercise_cases import graded, mdps
from hypothesis import given, strategies as st
from hypothesis.extra.numpy import arrays

from rldt_course.envs.gridworld import GridWorldEnv
from rldt_course.grading import Exercise
from rldt_course.planning import greedy_policy, value_iteration

EXERCISE = Exercise(
    "ex01_value_iteration",
    graded_reference=["rldt_course.planning:value_iteration", "rldt_course.planning:greedy_policy"],
)

q_tables = arrays(
    np.float64,
    st.tuples(st.integers(1, 8), st.integers(1, 5)),
    elements=st.sampled_from([-2.0, -1.0, 0.0, 0.5, 1.0, 3.25]),  # repeated values: ties happen
)


@pytest.mark.points(1)
@graded(40)
@given(q=q_tables)
def test_state_values_are_the_best_action_value(ex, q):
    values = ex.state_values(q)
    np.testing.assert_allclose(values, q.max(axis=1), err_msg="V(s) must be max_a Q(s, a)")
    assert np.shape(values) == (q.shape[0],)


@pytest.mark.points(1)
@graded(40)
@given(q=q_tables)
def test_greedy_policy_is_eq2_with_lowest_action_on_ties(ex, q):
    policy = np.asarray(ex.greedy_policy(q))
    np.testing.assert_array_equal(policy, greedy_policy(q), err_msg="pi(s) = argmax_a Q(s, a), lowest a among ties")


@pytest.mark.points(3)
@graded(40)
@given(mdp=mdps(), seed=st.integers(0, 1000))
def test_bellman_backup_is_one_sweep_of_eq1(ex, mdp, seed):
    transitions, rewards, gamma = mdp
    q = np.random.default_rng(seed).normal(size=rewards.shape)
    # One sweep of the reference: start at q and stop after the first sweep (any change is below inf).
    expected, _ = value_iteration(transitions, rewards, gamma=gamma, tolerance=np.inf, initial_q=q)
    got = ex.bellman_backup(transitions, rewards, q, gamma)
    np.testing.assert_allclose(got, expected, atol=1e-9, err_msg="R(s, a) + gamma * sum_s2 P(s2|s,a) V(s2)")


@pytest.mark.points(3)
@graded(30)
@given(mdp=mdps())
def test_value_iteration_matches_the_reference(ex, mdp):
    transitions, rewards, gamma = mdp
    expected_q, _ = value_iteration(transitions, rewards, gamma=gamma, tolerance=1e-10)
    q, policy = ex.value_iteration(transitions, rewards, gamma=gamma, tolerance=1e-10)
    np.testing.assert_allclose(q, expected_q, atol=1e-7, err_msg="Q* differs from rldt_course.planning's")
    policy = np.asarray(policy)
    # Eq. 2: every chosen action is a best one (ties may be broken either way after rounding).
    chosen = expected_q[np.arange(len(policy)), policy]
    np.testing.assert_allclose(chosen, expected_q.max(axis=1), atol=1e-6, err_msg="the policy is not greedy in Q*")


@pytest.mark.points(2)
def test_value_iteration_solves_the_fig2_gridworld(ex):
    env = GridWorldEnv()
    transitions, rewards = env.true_model()
    q, policy = ex.value_iteration(transitions, rewards, gamma=0.99)
    expected_q, _ = value_iteration(transitions, rewards, gamma=0.99)
    np.testing.assert_allclose(q, expected_q, atol=1e-4)
    # Following the student's policy from the start takes the shortest way through the door.
    x, y, total = *env.start, 0.0
    for _ in range(4 * env.width * env.height):
        nx, ny = env.transition(x, y, int(policy[x * env.height + y]))
        total += env.goal_reward if (nx, ny) == env.goal else env.step_reward
        x, y = nx, ny
        if (x, y) == env.goal:
            break
    assert (x, y) == env.goal, "the greedy policy never reaches the goal"
    assert total == env.optimal_return()
