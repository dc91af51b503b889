"""Exercise 6 (R-MAX's known test and optimistic model), graded against rldt_course.agents.RMax and models.with_optimism."""

import gymnasium as gym
import numpy as np
import pytest
import scipy.sparse as sparse
from exercise_cases import graded, random_mdp
from hypothesis import given, strategies as st
from hypothesis.extra.numpy import arrays

from rldt_course.agents import RMax
from rldt_course.experiments import run_episode
from rldt_course.grading import Exercise
from rldt_course.models import ModelArrays, TabularModel, with_optimism
from rldt_course.spaces import StateSpace

EXERCISE = Exercise(
    "ex06_rmax",
    may_import={"rldt_course.agents": ["RMax"], "rldt_course.planning": ["value_iteration"]},
    graded_reference=["rldt_course.models:with_optimism", "rldt_course.models:TabularModel.known",
                      "rldt_course.agents:RMax.compute_values"],
)


@st.composite
def learned_models(draw):
    n_states, n_actions = draw(st.integers(1, 6)), draw(st.integers(1, 4))
    transitions, rewards = random_mdp(draw(st.integers(0, 2**31 - 1)), n_states, n_actions, terminal_mass=0.5)
    terminals = 1.0 - transitions.sum(axis=2)
    known = draw(arrays(np.bool_, (n_states, n_actions)))
    rmax = draw(st.sampled_from([1.0, 10.0, 20.0]))
    gamma = draw(st.sampled_from([0.5, 0.9, 0.99]))
    return transitions, rewards, terminals, known, rmax, gamma


@pytest.mark.points(2)
@graded(40)
@given(visits=arrays(np.int64, st.tuples(st.integers(1, 6), st.integers(1, 4)), elements=st.integers(0, 6)),
       threshold=st.integers(1, 5))
def test_known_state_actions_match_the_tabular_model(ex, visits, threshold):
    model = TabularModel(StateSpace((visits.shape[0],)), visits.shape[1], known_threshold=threshold)
    for state, action in np.argwhere(visits > 0):
        for _ in range(visits[state, action]):
            model.add(int(state), int(action), 0.0, int(state), False)
    np.testing.assert_array_equal(np.asarray(ex.known_state_actions(visits, threshold), dtype=bool), model.known())


@pytest.mark.points(1)
def test_optimistic_value(ex):
    for rmax, gamma in [(10.0, 0.99), (20.0, 0.9), (1.0, 0.0)]:
        assert ex.optimistic_value(rmax, gamma) == pytest.approx(rmax / (1 - gamma))


@pytest.mark.points(4)
@graded(50)
@given(case=learned_models())
def test_optimistic_model_matches_with_optimism(ex, case):
    transitions, rewards, terminals, known, rmax, gamma = case
    n_states, n_actions = rewards.shape
    originals = [a.copy() for a in (transitions, rewards, terminals)]
    arrays_ = ModelArrays(sparse.csr_matrix(transitions.reshape(n_states * n_actions, n_states)), rewards, terminals)
    expected = with_optimism(arrays_, ~known, rmax / (1 - gamma))
    (got_transitions, got_rewards, got_terminals), after = ex.run(optimistic_model_in_child, transitions, rewards,
                                                                  terminals, known, rmax, gamma)
    np.testing.assert_allclose(np.asarray(got_transitions).reshape(n_states * n_actions, n_states),
                               expected.transitions.toarray(), err_msg="transitions")
    np.testing.assert_allclose(got_rewards, expected.rewards, err_msg="rewards")
    np.testing.assert_allclose(got_terminals, expected.terminals, err_msg="terminals")
    for original, now in zip(originals, after):
        np.testing.assert_array_equal(original, now, err_msg="optimistic_model must not change its inputs")


def optimistic_model_in_child(student, transitions, rewards, terminals, known, rmax, gamma):
    result = student.optimistic_model(transitions, rewards, terminals, known, rmax, gamma)
    return tuple(result), (transitions, rewards, terminals)


@pytest.mark.points(3)
def test_student_rmax_follows_the_reference_on_the_gridworld(ex):
    env = gym.make("rldt_course/GridWorld-v0")
    for known_threshold in (1, 2):
        mine, q = ex.run(student_rmax_in_child, known_threshold)
        agent = RMax(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward,
                     known_threshold=known_threshold, seed=3)
        expected = [run_episode(env, agent, seed=episode).reward for episode in range(12)]
        assert mine == expected, f"M = {known_threshold}: returns differ from the reference R-MAX's"
        np.testing.assert_allclose(q, agent.q_, atol=1e-6)
        assert mine[-1] == env.unwrapped.optimal_return()


def student_rmax_in_child(student, known_threshold):
    env = gym.make("rldt_course/GridWorld-v0")
    agent = student.StudentRMax(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward,
                                known_threshold=known_threshold, seed=3)
    return [run_episode(env, agent, seed=episode).reward for episode in range(12)], agent.q_
