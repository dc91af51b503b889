"""Recording a trial episode by episode (rldt_course.learning_history): the same episodes as run_trial,
and snapshots that are the model as it was then."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from rldt_course.agents import RLDT, RMax
from rldt_course.envs.penalty_kick import GOAL_REWARD, KICK
from rldt_course.experiments import run_trial
from rldt_course.learning_history import (
    KickBelief, kicks_tried, leg_path_mm, record_learning, record_trial, tree_snapshot,
)

KICK_ENV = "rldt_course/PenaltyKickTable-v0"
EXPERIMENT_1 = {"ball_offset_mm": 30.0, "table": "fixed_ball"}


@pytest.fixture(scope="module")
def kick_table():
    return gym.make(KICK_ENV, **EXPERIMENT_1).unwrapped.table


@pytest.fixture(scope="module")
def kick_history(kick_table):
    return record_trial(RLDT, KICK_ENV, n_episodes=25, trial=1, env_kwargs=EXPERIMENT_1,
                        snapshot=KickBelief(kick_table, 30.0))


@pytest.mark.parametrize("agent", [RLDT, RMax])
def test_record_trial_runs_the_same_episodes_as_run_trial(agent):
    recorded = record_trial(agent, KICK_ENV, n_episodes=15, trial=2, seed=3, env_kwargs=EXPERIMENT_1)
    expected = run_trial(agent, KICK_ENV, n_episodes=15, trial=2, seed=3, env_kwargs=EXPERIMENT_1)
    assert recorded.results().equals(expected)
    assert [len(record.steps) for record in recorded.episodes] == expected["steps"].tolist()
    assert [sum(step.reward for step in record.steps) for record in recorded.episodes] == expected["reward"].tolist()


def test_steps_chain_into_a_path_and_carry_the_mode_of_each_act():
    env = gym.make("rldt_course/GridWorld-v0")
    agent = RLDT(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward, seed=1)
    history = record_learning(agent, env, 4, seed=0, reseed_each_episode=True)
    modes = [mode for record in history.episodes for mode in record.modes]
    assert modes == agent.mode_history_  # one mode per act, in order
    for record in history.episodes:
        path = record.path
        assert path[0] == tuple(env.unwrapped.start) and path[-1] == tuple(env.unwrapped.goal)
        for step, (here, there) in zip(record.steps, zip(path, path[1:])):
            assert env.unwrapped.transition(*here, step.action) == there
        assert [step.terminated for step in record.steps] == [False] * (len(record.steps) - 1) + [True]
        assert not any(step.truncated for step in record.steps)
    # The visits are a copy per episode: they add up to the steps taken so far.
    totals = np.cumsum([record.row["steps"] for record in history.episodes])
    assert [int(record.visits.sum()) for record in history.episodes] == totals.tolist()
    assert history.agent is agent


def test_tree_snapshots_are_the_tree_as_it_was_after_each_episode():
    env = gym.make("rldt_course/GridWorld-v0")
    agent = RLDT(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward, seed=0)
    history = record_learning(agent, env, 6, seed=0, reseed_each_episode=True, snapshot=tree_snapshot(0))
    totals = np.cumsum([record.row["steps"] for record in history.episodes])
    assert [record.snapshot.n_experiences_ for record in history.episodes] == totals.tolist()
    # Episode 1's tree, rebuilt from the first episode's experiences alone, is the same tree.
    first = history.episode(1)
    from rldt_course.trees import C45Tree
    X = [(step.action, *step.observation) for step in first.steps]
    dx = [step.next_observation[0] - step.observation[0] for step in first.steps]
    assert first.snapshot.to_text(["action", "x", "y"]) == C45Tree.from_data(X, dx).to_text(["action", "x", "y"])
    assert history.episode(6).snapshot.to_text() == agent.model_.feature_trees_[0].to_text()


def test_the_same_seeds_give_the_same_history():
    a = record_trial(RLDT, KICK_ENV, n_episodes=10, trial=4, env_kwargs=EXPERIMENT_1)
    b = record_trial(RLDT, KICK_ENV, n_episodes=10, trial=4, env_kwargs=EXPERIMENT_1)
    assert [r.steps for r in a.episodes] == [r.steps for r in b.episodes]


def test_kick_belief_is_the_reward_trees_goal_probability_averaged_over_the_cameras_ball_bins(kick_history, kick_table):
    agent = kick_history.agent
    belief = KickBelief(kick_table, 30.0)
    row = kick_table.offset_index(30.0)
    tree = agent.model_.reward_tree_
    expected = []
    for leg, leg_bin in enumerate(kick_table.leg_bins):
        counts = kick_table.ball_bins[row, leg]
        assert counts.sum() > 0  # the fixed-ball table saw the ball from every leg position
        expected.append(sum(counts[b] / counts.sum() * tree.predict((KICK, b, leg_bin)).get(GOAL_REWARD, 0.0)
                            for b in np.flatnonzero(counts)))
    np.testing.assert_allclose(belief(agent), expected, atol=1e-12)
    np.testing.assert_allclose(kick_history.episode(len(kick_history)).snapshot, expected, atol=1e-12)
    # Before any experience the model predicts nothing.
    env = gym.make(KICK_ENV, **EXPERIMENT_1)
    fresh = RLDT(env.observation_space, env.action_space, rmax=20.0, seed=0)
    assert np.isnan(belief(fresh)).all()


def test_kick_belief_needs_a_calibrated_offset(kick_table):
    with pytest.raises(ValueError, match="not a calibrated offset"):
        KickBelief(kick_table, 31.0)


def test_kicks_tried_counts_the_kicks_and_goals_of_the_episodes_so_far(kick_history, kick_table):
    legs = kick_table.foot_shifts_mm
    for upto in (1, 5, len(kick_history)):
        tried = kicks_tried(kick_history, upto, legs)
        expected_kicks, expected_goals = {}, {}
        for record in kick_history.episodes[:upto]:
            if record.steps[-1].action == KICK:  # a kick ends its episode where it was taken from
                leg = record.row["final_leg_mm"]
                expected_kicks[leg] = expected_kicks.get(leg, 0) + 1
                expected_goals[leg] = expected_goals.get(leg, 0) + (record.row["outcome"] == "goal")
        assert {leg: n for leg, n in tried["kicks"].items() if n} == expected_kicks
        assert {leg: n for leg, n in tried["goals"].items() if n} == {leg: n for leg, n in expected_goals.items() if n}
    assert kicks_tried(kick_history, len(kick_history), legs)["kicks"].sum() > kicks_tried(kick_history, 1, legs)["kicks"].sum()
    with pytest.raises(ValueError, match="not in this history"):
        kicks_tried(kick_history, len(kick_history) + 1, legs)


def test_leg_path_starts_at_the_start_and_ends_where_the_episode_did(kick_history, kick_table):
    for record in kick_history.episodes:
        path = leg_path_mm(record)
        assert path[0] == kick_table.foot_shifts_mm[kick_table.start_index]
        assert path[-1] == record.row["final_leg_mm"]
        assert len(path) == record.row["steps"] + 1


def test_bad_arguments_say_what_to_do():
    env = gym.make("rldt_course/GridWorld-v0")
    agent = RLDT(env.observation_space, env.action_space, rmax=10.0, seed=0)
    with pytest.raises(ValueError, match="positive integer"):
        record_learning(agent, env, 0)
    with pytest.raises(ValueError, match="needs a seed"):
        record_learning(agent, env, 2, reseed_each_episode=True)
