"""The paper's Fig. 2: the tree RL-DT learns for the change in x in the gridworld.

Section IV: the tree first splits on the action (LEFT); when the action is neither LEFT nor
RIGHT it predicts a change of 0; where walls block a move it has splits on x and y, some
specific to a single state.  Asserted on the tree's structure, not on a printout.
"""

import gymnasium as gym
import pytest

import rldt_course  # noqa: F401
from rldt_course.agents import RLDT
from rldt_course.envs.gridworld import LEFT, RIGHT
from rldt_course.experiments import run_episode
from rldt_course.trees import Leaf, Split

ACTION, X, Y = 0, 1, 2  # the tree's inputs <a, x, y>


def learned_delta_x_tree(seed, n_episodes=10):
    env = gym.make("rldt_course/GridWorld-v0")
    agent = RLDT(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward, seed=seed)
    for episode in range(n_episodes):
        run_episode(env, agent, seed=episode)
    return agent.model_.feature_trees_[0], env.unwrapped


def splits_below(node):
    if isinstance(node, Leaf):
        return []
    return [node] + splits_below(node.true_branch) + splits_below(node.false_branch)


@pytest.mark.parametrize("seed", range(5))
def test_learned_delta_x_tree_has_the_fig2_shape(seed):
    tree, env = learned_delta_x_tree(seed)
    root = tree.root_
    # First split: action = LEFT.
    assert isinstance(root, Split) and (root.feature, root.kind, root.value) == (ACTION, "categorical", LEFT)
    left_subtree, others = root.true_branch, root.false_branch
    # Then action = RIGHT; neither LEFT nor RIGHT: one leaf predicting no change in x.
    assert isinstance(others, Split) and (others.feature, others.kind, others.value) == (ACTION, "categorical", RIGHT)
    assert isinstance(others.false_branch, Leaf) and set(others.false_branch.counts) == {0}
    # Under LEFT and under RIGHT the tree splits on the state, where the border and walls block moves:
    # on x in both, and on y (the door) in at least one of them.
    features = [{split.feature for split in splits_below(subtree)} for subtree in (left_subtree, others.true_branch)]
    assert all(X in found for found in features) and Y in features[0] | features[1]
    # A prediction specific to a single state: LEFT from x = 3 moves only through the door (y = 2),
    # which every run crosses on its way to the goal.
    for y in range(env.height):
        expected = -1 if y == 2 else 0
        assert tree.predict((LEFT, 3, y)) == {expected: 1.0}


def test_learned_delta_x_tree_is_right_in_every_state():
    tree, env = learned_delta_x_tree(seed=0, n_episodes=30)
    for x in range(env.width):
        for y in range(env.height):
            for action in range(4):
                nx, _ = env.transition(x, y, action)
                if (x, y) != env.goal:
                    assert tree.predict((action, x, y)) == {nx - x: 1.0}
