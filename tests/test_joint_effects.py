"""RL-DT beyond the paper (notebook 10): the joint effect tree and the known-model rule.

The defaults stay the paper's RL-DT (tests/test_golden.py); these switches are checked here.
"""

import gymnasium as gym
import numpy as np
import pytest

from rldt_course.agents import RLDT
from rldt_course.agents.rldt import EXPLOITATION, EXPLORATION, model_known
from rldt_course.joint_effects import JointTreeModel, apply_effects, joint_effect
from rldt_course.model_error import total_variation
from rldt_course.models import TreeModel
from rldt_course.spaces import StateSpace

LAKE = "rldt_course/FactoredFrozenLake-v0"


def test_a_joint_effect_is_every_features_change_and_the_end():
    assert joint_effect((1, 2), (2, 2), False) == (1, 0, False)
    assert joint_effect((3, 0), (3, 1), True) == (0, 1, True)


def test_apply_effects_keeps_row_or_column_apart_clips_and_splits_off_the_end():
    effects = {(1, 0, False): 0.25, (0, -1, False): 0.25, (0, 1, True): 0.25, (0, 1, False): 0.25}
    continuing, ends = apply_effects((3, 0), effects, (4, 4))
    # Down from the last row clips to staying put, and so does left from column 0: they add up.
    assert continuing == {(3, 0): 0.5, (3, 1): 0.25}
    assert ends == 0.25


def lake_outcomes():
    """Every state-action of the slippery lake with each of its outcomes once, as experiences."""
    env = gym.make(LAKE).unwrapped
    experiences = []
    for state in range(16):
        for action in range(4):
            for _, next_state, reward, done in env.inner.P[state][action]:
                experiences.append((divmod(state, 4), action, float(reward), divmod(next_state, 4), bool(done)))
    return env, experiences


def test_the_joint_tree_learns_the_slippery_lake_exactly_where_eq3s_product_cannot():
    env, experiences = lake_outcomes()
    transitions, _, terminals = env.true_transitions()
    acted_from = terminals.max(axis=1) < 1.0
    joint, product = JointTreeModel(StateSpace((4, 4)), 4), TreeModel(StateSpace((4, 4)), 4)
    for experience in experiences:
        joint.add(*experience)
        product.add(*experience)
    joint_error = total_variation(joint.to_arrays(), transitions, terminals)[acted_from]
    product_error = total_variation(product.to_arrays(), transitions, terminals)[acted_from]
    np.testing.assert_allclose(joint_error, 0.0, atol=1e-12)
    assert product_error.mean() > 0.2  # 0.28 from the same data: diagonal moves, standing in holes


def test_the_joint_models_arrays_are_its_predictions_and_stay_the_same_object_while_nothing_changes():
    _, experiences = lake_outcomes()
    space = StateSpace((4, 4))
    model = JointTreeModel(space, 4)
    empty = model.to_arrays()
    assert empty.transitions[space.index((2, 1)) * 4 + 3, space.index((2, 1))] == 1.0  # nothing seen: no change
    assert model.predict((2, 1), 3) == ({(2, 1): 1.0}, 0.0, 0.0)
    for experience in experiences[::3]:
        model.add(*experience)
    arrays = model.to_arrays()
    assert model.to_arrays() is arrays
    for state in space.all_features():
        for action in range(4):
            continuing, reward, ends = model.predict(tuple(int(v) for v in state), action)
            row = arrays.transitions[space.index(tuple(state)) * 4 + action].toarray().ravel()
            expected = np.zeros(16)
            for next_state, probability in continuing.items():
                expected[space.index(next_state)] += probability
            np.testing.assert_allclose(row, expected, atol=1e-12)
            assert arrays.rewards[space.index(tuple(state)), action] == pytest.approx(reward)
            assert arrays.terminals[space.index(tuple(state)), action] == pytest.approx(ends)
            assert row.sum() + ends == pytest.approx(1.0)
    changed = model.add((0, 0), 1, 1.0, (1, 0), True)  # a new outcome there: the model changes
    assert changed and model.to_arrays() is not arrays


def test_rldt_plans_on_the_joint_model_when_asked_and_refuses_absolute_joint_effects():
    env = gym.make(LAKE)
    agent = RLDT(env.observation_space, env.action_space, rmax=1.0, model="joint-tree", seed=0)
    assert isinstance(agent.model_, JointTreeModel)
    with pytest.raises(ValueError, match="relative changes only"):
        RLDT(env.observation_space, env.action_space, rmax=1.0, model="joint-tree", relative_effects=False)
    with pytest.raises(ValueError, match="'joint-tree'"):
        RLDT(env.observation_space, env.action_space, rmax=1.0, model="joint")


def test_model_known_counts_only_the_states_acted_in():
    assert not model_known(np.zeros((3, 2), dtype=int), 1)  # nothing acted in: nothing known
    assert model_known(np.array([[5, 6], [0, 0]]), 5)  # state 1 was never acted in (a hole, the goal)
    assert not model_known(np.array([[5, 4], [0, 0]]), 5)


def test_the_known_model_rule_exploits_a_known_model_and_is_off_by_default():
    env = gym.make(LAKE)
    assert RLDT(env.observation_space, env.action_space, rmax=1.0).known_threshold is None
    for bad in (0, 2.5, True, "5"):
        with pytest.raises(ValueError, match="known_threshold"):
            RLDT(env.observation_space, env.action_space, rmax=1.0, known_threshold=bad)
    paper = RLDT(env.observation_space, env.action_space, rmax=1.0, seed=0)
    known = RLDT(env.observation_space, env.action_space, rmax=1.0, seed=0, known_threshold=2)
    for agent in (paper, known):
        agent.visits_[0] = 2  # the start tried twice each way, nothing else acted in; the model predicts no reward
    assert paper.check_policy(0)  # no reward reachable: the paper explores
    assert not known.check_policy(0)  # the model is known: exploit it
    known.visits_[0, 3] = 1
    assert known.check_policy(0)


@pytest.mark.slow
def test_the_joint_model_and_the_rule_recover_on_the_slippery_lake_where_rldt_does_not():
    # A short seeded run (trial 0 of seed 0, 150 episodes); notebook 10 and sweeps/frozen_lake.toml measure it in full.
    from rldt_course.experiments import make_agent, run_episode, trial_seeds

    def final_goal_chance(**kwargs):
        env = gym.make(LAKE)
        env_seed, agent_seed = trial_seeds(0, 0)
        agent = make_agent(RLDT, env, agent_seed, kwargs)
        for episode in range(150):
            run_episode(env, agent, seed=env_seed if episode == 0 else None)
        modes = agent.mode_history_
        transitions, rewards, _ = env.unwrapped.true_transitions()
        policy, states, value = agent.q_.argmax(axis=1), np.arange(16), np.zeros(16)
        for _ in range(100):
            value = rewards[states, policy] + transitions[states, policy] @ value
        return value[0], modes

    fixed, fixed_modes = final_goal_chance(model="joint-tree", known_threshold=5)
    paper, _ = final_goal_chance()
    assert fixed > 0.7 and fixed > paper + 0.3  # measured: 0.74 against 0.29
    assert fixed_modes[-1] == EXPLOITATION and EXPLORATION in fixed_modes
