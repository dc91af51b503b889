"""Exercise 3 (building and querying a C4.5 tree), graded against rldt_course.trees.C45Tree.

The student's grow_tree gets the reference's split chooser here, so this exercise is graded on
its own, whatever the state of exercise 2.  The functions named ``*_in_child`` run in the
student's child process (``ex.run``): they build the student's trees there and return plain data.
"""

import gymnasium as gym
import numpy as np
import pytest
from exercise_cases import graded, labelled_inputs, reference_splitter
from hypothesis import given, strategies as st

from rldt_course.agents import RLDT
from rldt_course.envs.gridworld import GridWorldEnv
from rldt_course.experiments import run_episode
from rldt_course.grading import Exercise
from rldt_course.trees import C45Tree, Leaf

EXERCISE = Exercise(
    "ex03_c45_tree",
    graded_reference=["rldt_course.trees:C45Tree"],
    siblings=["ex02_information_gain"],
)


def assert_same_tree(student, reference, path="root"):
    """The student's nodes (as returned by the child) mirror the reference's: same tests, same leaf counts."""
    kind = getattr(student, "type_name", type(student).__name__)
    if isinstance(reference, Leaf):
        assert kind == "LeafNode", f"{path}: expected a leaf {reference.counts}, got {student}"
        assert dict(student.counts) == dict(reference.counts), f"{path}: leaf counts differ"
        return
    assert kind == "SplitNode", f"{path}: expected the split {reference.describe()}, got {student}"
    assert (student.feature, student.kind, float(student.value)) == (reference.feature, reference.kind, reference.value), (
        f"{path}: expected the split {reference.describe()}"
    )
    assert student.gain == pytest.approx(reference.gain, abs=1e-9)
    assert_same_tree(student.true_branch, reference.true_branch, path + " -> yes")
    assert_same_tree(student.false_branch, reference.false_branch, path + " -> no")


def queries(X, n=20, seed=0):
    """Inputs seen and unseen (the tree must predict for states never visited)."""
    rng = np.random.default_rng(seed)
    unseen = rng.integers(-1, X.max() + 2, size=(n, X.shape[1]))
    return np.vstack([X, unseen])


@pytest.mark.points(1)
@graded(40)
@given(feature=st.integers(0, 2), kind=st.sampled_from(["numeric", "categorical"]), value=st.integers(0, 3),
       x=st.lists(st.integers(0, 4), min_size=3, max_size=3))
def test_passes(ex, feature, kind, value, x):
    expected = x[feature] > value if kind == "numeric" else x[feature] == value
    assert ex.run(passes_in_child, feature, kind, value, x) == expected


def passes_in_child(student, feature, kind, value, x):
    leaf = student.LeafNode({0: 1})
    return bool(student.passes(student.SplitNode(feature, kind, float(value), 1.0, leaf, leaf), x))


@pytest.mark.points(2)
@graded(40)
@given(data=labelled_inputs())
def test_grow_tree_builds_the_reference_tree(ex, data):
    X, Y = data
    assert_same_tree(ex.grow_tree(X, Y, reference_splitter), C45Tree.from_data(X, Y).root_)


@pytest.mark.points(2)
@graded(25)
@given(data=labelled_inputs())
def test_c45_with_your_own_split_search_builds_the_reference_tree(ex, data):
    # The whole algorithm: your split search of exercise 2 (grow_tree's default splitter) and your growth.
    X, Y = data
    assert_same_tree(ex.grow_tree(X, Y), C45Tree.from_data(X, Y).root_)


@pytest.mark.points(2)
@graded(40)
@given(data=labelled_inputs())
def test_predict_and_predict_mean_match_the_reference(ex, data):
    X, Y = data
    reference = C45Tree.from_data(X, Y)
    Q = queries(X)
    answers = ex.run(predictions_in_child, X, Y, Q)
    for x, (got, leaf, mean) in zip(Q, answers):
        expected = reference.predict(x)
        assert set(got) == set(expected) and all(got[k] == pytest.approx(p) for k, p in expected.items()), (
            f"predict({x.tolist()}) = {got}, expected {expected}"
        )
        assert leaf == "LeafNode", f"leaf_for({x.tolist()}) returned a {leaf}"
        assert mean == pytest.approx(reference.predict_mean(x)), f"predict_mean({x.tolist()})"


def predictions_in_child(student, X, Y, Q):
    tree = student.grow_tree(X, Y, reference_splitter)
    return [(student.predict(tree, x), type(student.leaf_for(tree, x)).__name__, student.predict_mean(tree, x))
            for x in Q]


@pytest.mark.points(1)
@graded(15)
@given(data=labelled_inputs(max_rows=30), order_seed=st.integers(0, 1000))
def test_student_tree_added_one_by_one_equals_the_reference(ex, data, order_seed):
    X, Y = data
    order = np.random.default_rng(order_seed).permutation(len(Y))
    reference = C45Tree.from_data(X, Y)
    Q = queries(X)
    outcomes, probabilities, n_experiences = ex.run(student_tree_in_child, X, Y, order, Q)
    ref_outcomes, ref_probabilities = reference.predict_many(Q)
    assert list(outcomes) == list(ref_outcomes)
    np.testing.assert_allclose(probabilities, ref_probabilities)
    assert n_experiences == len(Y)


def student_tree_in_child(student, X, Y, order, Q):
    tree = student.StudentTree(splitter=reference_splitter)
    for i in order:
        tree.add(X[i], Y[i])
    outcomes, probabilities = tree.predict_many(Q)
    return list(outcomes), probabilities, tree.n_experiences_


@pytest.mark.points(2)
def test_rldt_on_the_student_tree_learns_the_gridworld(ex):
    returns, root = ex.run(rldt_on_student_trees_in_child)
    assert returns[-3:] == [GridWorldEnv().optimal_return()] * 3, f"returns per episode: {returns}"
    # The learned change-in-x tree has the Fig. 2 shape: its first test is the action LEFT.
    assert root == (0, "categorical", 0.0), f"the change-in-x tree's first test is {root}, expected the action LEFT"


def rldt_on_student_trees_in_child(student):
    env = gym.make("rldt_course/GridWorld-v0")
    agent = RLDT(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward, seed=0,
                 tree_factory=lambda: student.StudentTree(splitter=reference_splitter))
    returns = [run_episode(env, agent, seed=episode).reward for episode in range(8)]
    root = agent.model_.feature_trees_[0].root_
    return returns, (getattr(root, "feature", None), getattr(root, "kind", None), getattr(root, "value", None))

