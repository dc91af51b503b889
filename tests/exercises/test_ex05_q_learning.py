"""Exercise 5 (Q-learning update, epsilon-greedy), graded against rldt_course.agents.QLearning."""

import gymnasium as gym
import numpy as np
import pytest
from exercise_cases import graded
from hypothesis import given, strategies as st
from hypothesis.extra.numpy import arrays

from rldt_course.agents import QLearning
from rldt_course.experiments import run_episode
from rldt_course.grading import Exercise

EXERCISE = Exercise(
    "ex05_q_learning",
    may_import={"rldt_course.agents": ["QLearning"]},
    graded_reference=["rldt_course.agents:QLearning.act", "rldt_course.agents:QLearning.observe",
                      "rldt_course.agents.action_selection:greedy_action"],
)

values = st.sampled_from([-3.0, -1.0, 0.0, 0.0, 0.5, 2.0, 10.0])


@st.composite
def q_learning_steps(draw):
    n_states, n_actions = draw(st.integers(1, 6)), draw(st.integers(1, 4))
    q = draw(arrays(np.float64, (n_states, n_actions), elements=values))
    step = (draw(st.integers(0, n_states - 1)), draw(st.integers(0, n_actions - 1)), draw(values),
            draw(st.integers(0, n_states - 1)), draw(st.booleans()))
    alpha = draw(st.sampled_from([0.1, 0.3, 1.0]))
    gamma = draw(st.sampled_from([0.0, 0.9, 0.99]))
    return q, step, alpha, gamma


def reference_agent(q, alpha=0.3, gamma=0.99, epsilon=0.1, seed=0):
    n_states, n_actions = q.shape
    agent = QLearning(gym.spaces.Discrete(n_states), gym.spaces.Discrete(n_actions),
                      alpha=alpha, gamma=gamma, epsilon=epsilon, seed=seed)
    agent.q_ = q.copy()
    return agent


@pytest.mark.points(1)
@graded(50)
@given(case=q_learning_steps())
def test_td_target(ex, case):
    q, (state, action, reward, next_state, terminated), _, gamma = case
    agent = reference_agent(q, alpha=1.0, gamma=gamma)  # with alpha = 1 the update lands on the target
    agent.observe(state, action, reward, next_state, terminated, False)
    assert ex.td_target(reward, q[next_state].copy(), terminated, gamma) == pytest.approx(agent.q_[state, action])


@pytest.mark.points(3)
@graded(50)
@given(case=q_learning_steps())
def test_q_learning_update_matches_the_reference_agent(ex, case):
    q, (state, action, reward, next_state, terminated), alpha, gamma = case
    agent = reference_agent(q, alpha=alpha, gamma=gamma)
    agent.observe(state, action, reward, next_state, terminated, False)
    mine, new_value = ex.run(q_learning_update_in_child, q.copy(), state, action, reward, next_state, terminated,
                             alpha, gamma)
    np.testing.assert_allclose(mine, agent.q_, err_msg="q after the update (only q[state, action] changes)")
    assert new_value == pytest.approx(agent.q_[state, action])


@pytest.mark.points(3)
@graded(40)
@given(q_row=arrays(np.float64, st.integers(1, 5), elements=values), epsilon=st.sampled_from([0.0, 0.1, 0.5, 1.0]),
       seed=st.integers(0, 10_000))
def test_epsilon_greedy_draws_like_the_reference_agent(ex, q_row, epsilon, seed):
    agent = reference_agent(q_row[None, :], epsilon=epsilon, seed=seed)
    expected = [agent.act(0) for _ in range(30)]
    got = ex.run(epsilon_greedy_in_child, q_row, epsilon, seed, 30)
    assert got == expected, "same generator, same draws: follow the order of draws in the docstring"


def q_learning_update_in_child(student, q, *step):
    new_value = student.q_learning_update(q, *step)  # updates q in place
    return q, new_value


def epsilon_greedy_in_child(student, q_row, epsilon, seed, n):
    rng = np.random.default_rng(seed)
    return [int(student.epsilon_greedy(q_row, epsilon, rng)) for _ in range(n)]


@pytest.mark.points(1)
def test_epsilon_greedy_explores_epsilon_of_the_time(ex):
    q_row = np.array([0.0, 5.0, 1.0, -2.0])
    choices = np.array(ex.run(epsilon_greedy_in_child, q_row, 0.1, 0, 20_000))
    # Greedy 90 % of the time plus a quarter of the random 10 %.
    assert abs(np.mean(choices == 1) - 0.925) < 0.01
    assert all(abs(np.mean(choices == a) - 0.025) < 0.006 for a in (0, 2, 3))
    assert set(ex.run(epsilon_greedy_in_child, q_row, 0.0, 1, 50)) == {1}


@pytest.mark.points(2)
def test_student_q_learning_follows_the_reference_on_the_gridworld(ex):
    mine, q = ex.run(student_q_learning_in_child)
    env = gym.make("rldt_course/GridWorld-v0")
    agent = QLearning(env.observation_space, env.action_space, seed=7)
    expected = [run_episode(env, agent, seed=episode).reward for episode in range(30)]
    assert mine == expected, "returns per episode differ from the reference Q-learning's"
    np.testing.assert_allclose(q, agent.q_)


def student_q_learning_in_child(student):
    env = gym.make("rldt_course/GridWorld-v0")
    agent = student.StudentQLearning(env.observation_space, env.action_space, seed=7)
    return [run_episode(env, agent, seed=episode).reward for episode in range(30)], agent.q_
