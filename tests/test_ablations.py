"""RL-DT's ablation switches (notebook 10): each turns one idea of section IV off, and only that one.

The defaults are the paper's RL-DT; tests/test_golden.py checks they leave its runs identical.
"""

import gymnasium as gym
import numpy as np
import pytest

from rldt_course.agents import RLDT
from rldt_course.agents.rldt import EXPLORATION, EXPLOITATION
from rldt_course.envs.gridworld import LEFT, RIGHT
from rldt_course.experiments import run_episode
from rldt_course.models import TabularModel, TreeModel
from rldt_course.spaces import StateSpace


def test_absolute_effects_predict_the_next_value_and_relative_ones_the_change():
    space = StateSpace((5, 3))
    for relative, expected in ((True, (2, 1)), (False, (0, 1))):
        model = TreeModel(space, 4, relative_effects=relative)
        for y in range(3):
            model.add((1, y), LEFT, -1.0, (0, y), False)  # LEFT from x = 1 always reaches x = 0
            model.add((1, y), RIGHT, -1.0, (2, y), False)
        # From x = 3 the relative model predicts one step left; the absolute one x = 0, as it saw.
        distribution, _, _ = model.predict((3, 1), LEFT)
        assert distribution == {expected: 1.0}
        arrays = model.to_arrays()
        row = arrays.transitions[space.index((3, 1)) * 4 + LEFT].toarray().ravel()
        assert row[space.index(expected)] == pytest.approx(1.0)


def test_an_absolute_model_with_nothing_seen_predicts_no_change():
    space = StateSpace((4, 4))
    model = TreeModel(space, 2, relative_effects=False)
    assert model.predict((2, 3), 1)[0] == {(2, 3): 1.0}
    arrays = model.to_arrays()
    assert arrays.transitions[space.index((2, 3)) * 2 + 1, space.index((2, 3))] == pytest.approx(1.0)


def test_the_tabular_ablation_plans_on_counts_and_sets_ch_only_when_an_estimate_moves():
    env = gym.make("rldt_course/GridWorld-v0")
    agent = RLDT(env.observation_space, env.action_space, rmax=10.0, model="tabular", seed=0)
    assert isinstance(agent.model_, TabularModel)
    assert agent.update_model((4, 0), LEFT, -1.0, (3, 0), False)       # first visit
    assert not agent.update_model((4, 0), LEFT, -1.0, (3, 0), False)   # the same outcome: estimates unchanged
    assert agent.update_model((4, 0), LEFT, -1.0, (4, 0), False)       # another outcome: they move
    assert agent.update_model((4, 0), LEFT, -1.0, (3, 0), False)       # and keep moving once stochastic
    arrays = agent.model_arrays()
    row = arrays.transitions[agent.state_space.index((4, 0)) * 4 + LEFT].toarray().ravel()
    assert row[agent.state_space.index((3, 0))] == pytest.approx(3 / 4)
    # Unvisited state-actions have no successors: the table does not generalize.
    assert arrays.transitions[agent.state_space.index((2, 2)) * 4 + LEFT].nnz == 0


def test_the_rmax_bonus_ablation_values_every_untried_state_action_and_has_no_modes():
    env = gym.make("rldt_course/GridWorld-v0")
    agent = RLDT(env.observation_space, env.action_space, rmax=10.0, exploration="r-max", seed=0)
    run_episode(env, agent, seed=0)
    agent.act(env.reset(seed=1)[0])  # plans with the visits as they are now
    assert agent._bonus is not None and np.array_equal(agent._bonus, agent.visits_ == 0)
    assert set(agent.mode_history_) == {EXPLORATION}  # untried state-actions remain: R-MAX's optimism holds
    # The paper's agent gives its bonus only to the least-visited reachable state-actions, in exploration mode.
    paper = RLDT(env.observation_space, env.action_space, rmax=10.0, seed=0)
    for _ in range(3):
        run_episode(env, paper)
    assert EXPLOITATION in paper.mode_history_


def test_the_rmax_bonus_ablation_exploits_once_everything_is_tried():
    env = gym.make("rldt_course/GridWorld-v0", width=2, height=1, start=(1, 0), goal=(0, 0), east_walls=())
    agent = RLDT(env.observation_space, env.action_space, rmax=10.0, exploration="r-max", seed=0)
    for episode in range(30):
        run_episode(env, agent, seed=episode)
    assert (agent.visits_[1] > 0).all() and agent.mode_ == EXPLOITATION


@pytest.mark.parametrize("kwargs, message", [
    ({"model": "trees"}, "model='trees'"),
    ({"exploration": "bonus"}, "exploration='bonus'"),
    ({"explore_threshold": "0.4"}, "explore_threshold='0.4'"),
])
def test_a_bad_switch_is_a_clear_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RLDT(gym.spaces.Discrete(3), gym.spaces.Discrete(2), rmax=1.0, **kwargs)


def test_the_default_switches_are_the_papers_rldt():
    env = gym.make("rldt_course/GridWorld-v0")
    runs = []
    for kwargs in ({}, {"relative_effects": True, "model": "tree", "exploration": "two-mode", "explore_threshold": 0.4}):
        agent = RLDT(env.observation_space, env.action_space, rmax=10.0, seed=3, **kwargs)
        runs.append([run_episode(env, agent, seed=episode).reward for episode in range(4)] + agent.mode_history_)
    assert runs[0] == runs[1]
