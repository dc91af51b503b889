"""Exercise 3 (building and querying a C4.5 tree), graded against rldt_course.trees.C45Tree.

The student's grow_tree gets the reference's split chooser here, so this exercise is graded on
its own, whatever the state of exercise 2.  The functions named ``*_in_child`` run in the
student's child process (``ex.run``): they build the student's trees there and return plain data.
"""

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
from exercise_cases import graded, labelled_inputs, reference_splitter
from hypothesis import given, strategies as st
from scipy import stats

from rldt_course import analysis
from rldt_course.agents import RLDT
from rldt_course.envs.gridworld import GridWorldEnv
from rldt_course.experiments import run_episode
from rldt_course.grading import Exercise
from rldt_course.learning_history import record_trial
from rldt_course.models import TreeModel
from rldt_course.spaces import StateSpace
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


@pytest.mark.points(1)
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


# Experiment 1 of section VI: the ball exactly 30 mm left of the mark, the fixed-ball kick table.
KICK_ENV = "rldt_course/PenaltyKickTable-v0"
EXPERIMENT_1 = {"ball_offset_mm": 30.0, "table": "fixed_ball"}
KICK_TRIALS = 3  # seeded as run_comparison seeds trials 0, 1, 2 (seed 0)
KICK_EPISODES = 30
BAND_TRIALS = 10  # the reference's trials behind the band a differing run's reward must lie in


def model_trees(model):
    """RL-DT's trees by name: one per state feature, the reward tree and the termination tree."""
    return {**{f"feature {i}": tree for i, tree in enumerate(model.feature_trees_)},
            "reward": model.reward_tree_, "termination": model.termination_tree_}


def experiment_1_trial(trial, tree_factory=None):
    """One trial of experiment 1, recorded: its rows, its actions per episode, its experiences and its final trees."""
    history = record_trial(RLDT, KICK_ENV, trial=trial, n_episodes=KICK_EPISODES, env_kwargs=EXPERIMENT_1,
                           agent_kwargs={} if tree_factory is None else {"tree_factory": tree_factory})
    return {"results": history.results(), "actions": [[step.action for step in r.steps] for r in history.episodes],
            "experiences": [(step.observation, step.action, step.reward, step.next_observation, step.terminated)
                            for r in history.episodes for step in r.steps],
            "trees": {name: tree.root_ for name, tree in model_trees(history.agent.model_).items()}}


def experiment_1_in_child(student, n_trials):
    """In the child: RL-DT on the student's tree, trials 0..n_trials-1 of experiment 1, as plain data."""
    return [experiment_1_trial(trial, lambda: student.StudentTree(splitter=reference_splitter))
            for trial in range(n_trials)]


def c45_trees_on(experiences):
    """The reference C4.5 trees RL-DT's model grows from these experiences."""
    env = gym.make(KICK_ENV, **EXPERIMENT_1)
    model = TreeModel(StateSpace.from_gym(env.observation_space), env.action_space.n)
    for experience in experiences:
        model.add(*experience)
    return {name: tree.root_ for name, tree in model_trees(model).items()}


def first_difference(reference_actions, your_actions):
    """Where two trials first act differently: (episode, step), counted from 1, or None."""
    for episode, (mine, theirs) in enumerate(zip(reference_actions, your_actions), start=1):
        for step, (a, b) in enumerate(zip(mine, theirs), start=1):
            if a != b:
                return episode, step
        if len(mine) != len(theirs):
            return episode, min(len(mine), len(theirs)) + 1
    return None


@pytest.mark.points(1)
def test_rldt_on_the_student_tree_learns_experiment_1(ex):
    """RL-DT on the student's tree learns the kick of experiment 1 as the reference RL-DT does, seed for seed.

    The student's trees must be C4.5's on the experiences they saw; then, on the same seeds, RL-DT acts
    as the reference does.  Only where it does not (value iteration broke a tie another way) does the
    test accept a run that still learns: a final policy among the two best, or the reference's own,
    and a mean cumulative reward within the reference's band.
    """
    references = [experiment_1_trial(trial) for trial in range(KICK_TRIALS)]
    yours = ex.run(experiment_1_in_child, KICK_TRIALS)
    for trial, run in enumerate(yours):
        for name, root in c45_trees_on(run["experiences"]).items():
            assert_same_tree(run["trees"][name], root, f"trial {trial}, {name} tree after {KICK_EPISODES} episodes: root")
    differences = [first_difference(r["actions"], y["actions"]) for r, y in zip(references, yours)]
    if not any(differences):
        return
    where = ", ".join(f"trial {t}: episode {d[0]}, step {d[1]}" for t, d in enumerate(differences) if d)
    table = gym.make(KICK_ENV, **EXPERIMENT_1).unwrapped.table
    start_leg = float(table.foot_shifts_mm[table.start_index])
    values = analysis.policy_values(analysis.kick_outcomes(table, EXPERIMENT_1["ball_offset_mm"]), start_leg_mm=start_leg)
    best_legs = analysis.best_leg_positions(values, 2)
    # Each trial ends kicking from one of the two best leg positions, or from where the reference ended on that seed.
    theirs = analysis.final_policies(pd.concat([r["results"] for r in references]), best_legs, last=10)
    mine = analysis.final_policies(pd.concat([y["results"] for y in yours]), best_legs, last=10)
    fine = mine["best"].to_numpy() | np.isclose(mine["leg_mm"].to_numpy(), theirs["leg_mm"].to_numpy())
    assert fine.all(), (
        f"RL-DT on your tree acts differently from the reference ({where}) and ends kicking from "
        f"{mine['leg_mm'].tolist()} mm: neither one of the two best leg positions {best_legs} mm nor where the "
        f"reference ended ({theirs['leg_mm'].tolist()} mm)"
    )
    # The mean cumulative reward of the trials lies in the band the reference's trials give a mean of that many
    # trials (Student's t, 95 %), from BAND_TRIALS trials of the reference.
    band_runs = references + [experiment_1_trial(trial) for trial in range(KICK_TRIALS, BAND_TRIALS)]
    reference_rewards = np.array([r["results"]["reward"].sum() for r in band_runs])
    half = (stats.t.ppf(0.975, len(reference_rewards) - 1) * reference_rewards.std(ddof=1)
            * np.sqrt(1 / len(reference_rewards) + 1 / KICK_TRIALS))
    low, high = reference_rewards.mean() - half, reference_rewards.mean() + half
    your_mean = float(np.mean([y["results"]["reward"].sum() for y in yours]))
    assert low <= your_mean <= high, (
        f"RL-DT on your tree acts differently from the reference ({where}); its mean cumulative reward "
        f"{your_mean:.1f} is outside the reference's 95 % band {low:.1f}..{high:.1f}"
    )
