"""The three agents: the shared interface, RL-DT's modes, seeding, bad input, and any discrete env."""

import os
import platform
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import rldt_course  # noqa: F401
from rldt_course.agents import RLDT, QLearning, RMax
from rldt_course.agents.rldt import EXPLOITATION, EXPLORATION
from rldt_course.experiments import run_episode

AGENTS = [RLDT, RMax, QLearning]


def make(agent_class, env, seed=0, **kwargs):
    return agent_class(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward, seed=seed, **kwargs)


def returns(agent_class, n_episodes, seed):
    env = gym.make("rldt_course/GridWorld-v0")
    agent = make(agent_class, env, seed)
    return [run_episode(env, agent, seed=seed * 1000 + episode).reward for episode in range(n_episodes)], agent


@pytest.mark.parametrize("agent_class", AGENTS)
def test_seeded_runs_are_identical(agent_class):
    first, agent_a = returns(agent_class, 15, seed=4)
    second, agent_b = returns(agent_class, 15, seed=4)
    assert first == second
    np.testing.assert_array_equal(agent_a.q_, agent_b.q_)


@pytest.mark.parametrize("agent_class", [RLDT, RMax])
def test_model_based_agents_reach_the_optimal_return_quickly(agent_class):
    rewards, _ = returns(agent_class, 10, seed=0)
    assert rewards[-1] == gym.make("rldt_course/GridWorld-v0").unwrapped.optimal_return()


def test_rldt_explores_until_it_finds_the_goal_then_exploits():
    env = gym.make("rldt_course/GridWorld-v0")
    agent = make(RLDT, env)
    observation, _ = env.reset(seed=0)
    assert agent.act(observation) in range(4) and agent.mode_ == EXPLORATION
    run_episode(env, agent, seed=1)
    for _ in range(3):
        run_episode(env, agent, seed=2)
    # After reaching the goal (+10) the model predicts a reward >= 40 % of rmax is reachable.
    assert agent.mode_ == EXPLOITATION
    assert EXPLORATION in agent.mode_history_ and agent.mode_history_[-1] == EXPLOITATION
    assert agent.visits_.sum() == agent.model_.n_experiences_


def test_rldt_exploration_bonus_goes_to_the_least_visited_reachable_state_actions():
    env = gym.make("rldt_course/GridWorld-v0")
    agent = make(RLDT, env)
    state = agent.state_space.index((4, 0))
    bonus = agent._least_visited(state)
    # The empty model predicts no change, so only the start state is reachable: its four actions get the bonus.
    assert bonus[state].all() and bonus.sum() == 4
    agent.observe(np.array([4, 0]), 1, -1.0, np.array([4, 1]), False, False)
    bonus = agent._least_visited(state)
    assert not bonus[state, 1] and bonus[state, 0]


def test_q_learning_update_is_the_paper_rule():
    env = gym.make("rldt_course/GridWorld-v0")
    agent = make(QLearning, env)
    assert (agent.alpha, agent.epsilon, agent.gamma) == (0.3, 0.1, 0.99)
    agent.q_[agent.state_space.index((0, 1))] = [0.0, 5.0, 0.0, 0.0]
    agent.observe(np.array([0, 0]), 1, -1.0, np.array([0, 1]), False, False)
    assert agent.q_[0, 1] == pytest.approx(0.3 * (-1.0 + 0.99 * 5.0))
    agent.observe(np.array([0, 0]), 2, 10.0, np.array([0, 1]), True, False)  # terminal: no future
    assert agent.q_[0, 2] == pytest.approx(0.3 * 10.0)


@pytest.mark.parametrize("agent_class", AGENTS)
def test_works_on_a_discrete_gymnasium_env_that_is_not_ours(agent_class):
    env = gym.make("FrozenLake-v1", is_slippery=False)
    agent = agent_class(env.observation_space, env.action_space, rmax=1.0, seed=0)
    total = sum(run_episode(env, agent, seed=episode).reward for episode in range(60 if agent_class is QLearning else 30))
    assert total >= 1.0  # it found the goal at least once


@pytest.mark.parametrize("agent_class", AGENTS)
def test_bad_observation_and_action_are_clear_errors(agent_class):
    env = gym.make("rldt_course/GridWorld-v0")
    agent = make(agent_class, env)
    with pytest.raises(ValueError, match="outside the state space MultiDiscrete\\(\\[5, 5\\]\\)"):
        agent.act(np.array([7, 0]))
    with pytest.raises(ValueError, match="expected 2 integer feature"):
        agent.act(np.array([1, 2, 3]))
    with pytest.raises(ValueError, match="action 4 is outside Discrete\\(4\\)"):
        agent.observe(np.array([0, 0]), 4, -1.0, np.array([0, 0]), False, False)


@pytest.mark.parametrize("agent_class", [RLDT, RMax])
def test_missing_rmax_is_a_clear_error(agent_class):
    env = gym.make("rldt_course/GridWorld-v0")
    with pytest.raises(ValueError, match="rmax=env.unwrapped.max_reward"):
        agent_class(env.observation_space, env.action_space)


@pytest.mark.parametrize("agent_class", AGENTS)
def test_non_discrete_spaces_are_clear_errors(agent_class):
    box = gym.spaces.Box(0.0, 1.0, shape=(2,))
    with pytest.raises(ValueError, match="not Discrete or MultiDiscrete"):
        agent_class(box, gym.spaces.Discrete(2), rmax=1.0)
    with pytest.raises(ValueError, match="action space .* is not Discrete"):
        agent_class(gym.spaces.Discrete(3), box, rmax=1.0)


@pytest.mark.parametrize("agent_class", [RLDT, RMax])
def test_a_sometimes_terminal_action_is_valued_exactly(agent_class):
    # One state, two actions. Action 0 ends the episode half the time (reward 1 either way);
    # action 1 ends it at once with reward 0. Exact: Q(0) = 1 + 0.99 * 0.5 * Q(0) = 1 / 0.505.
    space = gym.spaces.Discrete(1)
    agent = agent_class(space, gym.spaces.Discrete(2), rmax=1.0, seed=0, **({"known_threshold": 1} if agent_class is RMax else {}))
    for terminated in (True, False, True, False):
        agent.observe(0, 0, 1.0, 0, terminated, False)
    agent.observe(0, 1, 0.0, 0, True, False)
    agent.compute_values()
    assert agent.q_[0, 0] == pytest.approx(1 / 0.505, rel=1e-5)
    assert agent.q_[0, 1] == pytest.approx(0.0, abs=1e-9)


def _shifted_and_plain_spaces():
    """State spaces with and without shifted starts, one feature or several."""
    from rldt_course.spaces import StateSpace

    return [StateSpace.from_gym(gym.spaces.MultiDiscrete([81, 10])),
            StateSpace.from_gym(gym.spaces.MultiDiscrete([4, 3, 5], start=[2, -1, 0])),
            StateSpace.from_gym(gym.spaces.Discrete(6, start=3)), StateSpace((7, 2))]


def _random_observations(space, rng, n_kinds: int, n: int = 300):
    """(kind, observation) pairs inside and just outside ``space``: uint8 or float arrays, a plain int for a
    one-feature space, or an int array (kinds 0, 1, 2, then the rest)."""
    low = np.asarray(space.start or (0,) * space.n_features)
    for _ in range(n):
        kind = rng.integers(n_kinds)
        values = low + rng.integers(-2, np.asarray(space.nvec) + 2)
        yield kind, (values.astype(np.uint8) if kind == 0 and values.min() >= 0 else
                     values.astype(np.float64) if kind == 1 else
                     int(values[0]) if kind == 2 and space.single else values)


def test_state_index_is_index_of_features_with_the_same_errors():
    # The agents' one-pass state_index must give index(features(o)) for every observation, and the
    # same error where that raises (outside the space, wrong length, floats, a shifted start).
    rng = np.random.default_rng(0)
    for space in _shifted_and_plain_spaces():
        for _, observation in _random_observations(space, rng, n_kinds=4):
            try:
                expected = space.index(space.features(observation))
            except ValueError as error:
                with pytest.raises(ValueError, match=re.escape(str(error))):
                    space.state_index(observation)
                continue
            got = space.state_index(observation)
            assert got == expected and type(got) is int


def test_the_remembered_features_and_index_are_those_of_the_space_with_the_same_errors():
    # RL-DT reads a new observation's features and index in one pass (LastStateIndex.features): they must be
    # StateSpace.features and index of it, Python ints, with the same error where those raise.
    from rldt_course.spaces import LastStateIndex

    rng = np.random.default_rng(1)
    for space in _shifted_and_plain_spaces():
        remembered = LastStateIndex(space)
        for kind, observation in _random_observations(space, rng, n_kinds=5):
            if kind == 3 and isinstance(observation, np.ndarray):
                observation.flags.writeable = False  # remembered, as the environments' observations are
            try:
                features = space.features(observation)
                expected = (features, space.index(features))
            except ValueError as error:
                with pytest.raises(ValueError, match=re.escape(str(error))):
                    remembered.features(observation)
                continue
            for _ in range(2):  # read, then remembered (if it is read-only)
                got = remembered.features(observation)
                assert got == expected and all(type(v) is int for v in got[0]) and type(got[1]) is int
                assert remembered(observation) == expected[1]


def test_an_observation_is_indexed_again_unless_it_is_the_same_read_only_array():
    """R-MAX, Q-LEARNING and RL-DT remember the index of the last read-only observation; anything that can
    change in place is indexed afresh."""
    from gymnasium import spaces

    from rldt_course.spaces import LastStateIndex, StateSpace

    space = StateSpace.from_gym(spaces.MultiDiscrete([4, 5]))
    index = LastStateIndex(space)
    frozen = np.array([2, 3])
    frozen.flags.writeable = False
    assert index(frozen) == space.state_index(frozen) == 13
    assert index(frozen) == 13
    writeable = np.array([1, 1])
    assert index(writeable) == 6
    writeable[:] = (3, 4)  # the same object, changed in place
    assert index(writeable) == 19
    base = np.array([0, 2])
    view = base.view()
    view.flags.writeable = False  # read-only, but its data can change through base
    assert index(view) == 2
    base[:] = (1, 0)
    assert index(view) == 5
    assert index([3, 0]) == 15 and index(frozen) == 13
    frozen.flags.writeable = True  # it owns its data: it can be unfrozen and changed
    frozen[:] = (0, 1)
    assert index(frozen) == 1
    with pytest.raises(ValueError, match="outside the state space"):
        index(np.array([4, 0]))
    # RL-DT's features come from the same memory, with the same index.
    other = np.array([3, 2])
    other.flags.writeable = False
    assert index.features(other) == ((3, 2), 17) and index(other) == 17 and index.features(other) == ((3, 2), 17)
    assert index(frozen) == 1 and index.features(frozen) == ((0, 1), 1)
    writeable = np.array([1, 4])
    assert index.features(writeable) == ((1, 4), 9)
    writeable[:] = (2, 0)
    assert index.features(writeable) == ((2, 0), 10)
    with pytest.raises(ValueError, match="outside the state space"):
        index.features(np.array([0, 5]))


def test_features_are_remembered_by_the_values_whatever_array_holds_them(monkeypatch):
    """RL-DT's features of an observation are looked up by its values (LastStateIndex.features): an array
    changed in place, or another array with the same values, gets the features of the values it holds now."""
    from rldt_course.spaces import LastStateIndex, StateSpace

    space = StateSpace((4, 5), start=(1, 0))
    index = LastStateIndex(space)
    monkeypatch.setattr(LastStateIndex, "MAX_REMEMBERED", 3)
    held = np.array([2, 3])
    for values in [(2, 3), (4, 4), (2, 3), (1, 0), (3, 1), (2, 3)]:
        held[:] = values
        twin = np.array(values, dtype=np.int32)
        twin.flags.writeable = False
        features = space.features(held)
        expected = (features, space.index(features))
        assert index.features(held) == index.features(twin) == expected and index(twin) == expected[1]
        assert len(index._read) <= 3
    for _ in range(2):  # outside the space: the space's error, every time
        with pytest.raises(ValueError, match="outside the state space"):
            index.features(np.array([5, 0]))


@pytest.mark.parametrize("agent_class", [RMax, QLearning, RLDT])
def test_agents_given_writeable_observations_changed_in_place_learn_the_same(agent_class):
    """An env that writes its observations into two buffers in turn gets the same agent as one that
    returns read-only arrays (the index memory must not mistake a changed buffer for its old state)."""
    env = gym.make("rldt_course/PenaltyKickTable-v0", disable_env_checker=True, ball_offset_mm=None)
    agents = []
    for reuse in (False, True):
        agent = make(agent_class, env, seed=3, **({"known_threshold": 2} if agent_class is RMax else {}))
        buffers, turn = [np.zeros(2, dtype=np.int64), np.zeros(2, dtype=np.int64)], [0]

        def seen(observation):
            if not reuse:
                return observation
            turn[0] ^= 1
            buffers[turn[0]][:] = observation
            return buffers[turn[0]]

        observation, _ = env.reset(seed=11)
        observation = seen(observation)
        for _ in range(600):
            action = agent.act(observation)
            next_observation, reward, terminated, truncated, _ = env.step(action)
            next_observation = seen(next_observation)
            agent.observe(observation, action, reward, next_observation, terminated, truncated)
            observation = next_observation
            if terminated or truncated:
                observation = seen(env.reset()[0])
        agents.append(agent)
    np.testing.assert_array_equal(agents[0].q_, agents[1].q_)
    np.testing.assert_array_equal(agents[0].visits_, agents[1].visits_)
    assert agents[0].visits_.sum() == 600


def test_rmax_tabular_counts_are_the_sums_of_its_experiences():
    from rldt_course.models import TabularModel
    from rldt_course.spaces import StateSpace

    rng = np.random.default_rng(2)
    model = TabularModel(StateSpace((6, 4)), 3, known_threshold=2)
    states, actions = rng.integers(24, size=400), rng.integers(3, size=400)
    rewards, next_states, ends = rng.normal(size=400), rng.integers(24, size=400), rng.random(400) < 0.3
    visits, sums, known_now = np.zeros((24, 3), dtype=np.int64), np.zeros((24, 3)), []
    for s, a, r, t, end in zip(states.tolist(), actions.tolist(), rewards.tolist(), next_states.tolist(), ends.tolist()):
        visits[s, a] += 1
        sums[s, a] += r
        known_now.append(model.add(s, a, r, t, end) if len(known_now) % 2 else model.count(s, a, r, t, end) == 2)
        assert model.visits_[s, a] == visits[s, a]
    np.testing.assert_array_equal(model.reward_sums_, sums)  # the same additions in the same order
    np.testing.assert_array_equal(model.terminal_counts_, np.bincount(states[ends] * 3 + actions[ends],
                                                                      minlength=72).reshape(24, 3))
    assert sum(known_now) == int((visits >= 2).sum())  # each state-action became known once
    arrays = model.to_arrays()
    indptr, indices, probabilities, rewards_of = model.planning_arrays()  # what R-MAX plans with: the same numbers
    np.testing.assert_array_equal(indptr, arrays.transitions.indptr)
    np.testing.assert_array_equal(indices, arrays.transitions.indices)
    np.testing.assert_array_equal(probabilities, arrays.transitions.data)
    np.testing.assert_array_equal(rewards_of, arrays.rewards)
    continuing = np.zeros((72, 24))
    np.add.at(continuing, (states[~ends] * 3 + actions[~ends], next_states[~ends]), 1.0)
    np.testing.assert_array_equal(arrays.transitions.toarray(), continuing / np.maximum(visits, 1).reshape(-1, 1))


def test_greedy_action_breaks_ties_with_the_generator_and_refuses_nan():
    from rldt_course.agents.action_selection import greedy_action

    rng, reference = np.random.default_rng(4), np.random.default_rng(4)
    assert greedy_action(np.array([1.0, 3.0, 2.0]), rng) == 1  # no tie: the generator is not used
    assert rng.random() == reference.random()
    drawn = [greedy_action(np.array([5.0, 1.0, 5.0 - 1e-12, 5.0]), rng) for _ in range(40)]
    expected = [int(reference.choice([0, 2, 3])) for _ in range(40)]
    assert drawn == expected
    with pytest.raises(ValueError, match="NaN"):
        greedy_action(np.array([np.nan, np.nan]), rng)


def test_greedy_action_draws_what_the_generators_choice_draws_and_leaves_it_in_the_same_state():
    # (Seeded runs drew their ties with rng.choice; greedy_action takes the same integers from the generator.)
    from rldt_course.agents.action_selection import greedy_action

    for seed in range(30):
        rng, reference = np.random.default_rng(seed), np.random.default_rng(seed)
        for n_actions in range(2, 9):
            q_row = np.zeros(n_actions)
            q_row[seed % n_actions] = -1.0  # one action out of the tie (a two-action row: no tie is left)
            ties = [a for a in range(n_actions) if q_row[a] == 0.0]
            for _ in range(20):
                expected = int(reference.choice(ties)) if len(ties) > 1 else ties[0]
                assert greedy_action(q_row, rng) == expected
        assert rng.bit_generator.state == reference.bit_generator.state


def _random_model(rng, n_states, n_actions, density):
    import scipy.sparse as sparse

    from rldt_course.models import ModelArrays

    transitions = rng.random((n_states * n_actions, n_states)) * (rng.random((n_states * n_actions, n_states)) < density)
    rewards = rng.choice([-1.0, -2.0, 3.0, 7.9, 8.0, 20.0], size=(n_states, n_actions))
    return ModelArrays(sparse.csr_matrix(transitions), rewards, np.zeros_like(rewards))


@pytest.mark.parametrize("seed", range(5))
def test_check_policy_early_stopping_search_answers_as_the_whole_search(seed):
    """CHECK-POLICY's search stops at the first reward at the threshold: the answer is max(R over reachable) >= threshold."""
    from rldt_course.planning import reachable_states

    rng = np.random.default_rng(seed)
    n_states, n_actions = int(rng.integers(2, 30)), int(rng.integers(1, 4))
    agent = RLDT(gym.spaces.Discrete(n_states), gym.spaces.Discrete(n_actions), rmax=20.0)
    answers = set()
    for density in (0.02, 0.05, 0.1, 0.3):
        arrays = _random_model(rng, n_states, n_actions, density)
        if rng.random() < 0.3:
            arrays.rewards[rng.integers(n_states), rng.integers(n_actions)] = np.nan  # numpy's max is NaN then
        agent.model_arrays = lambda arrays=arrays: arrays
        for state in range(n_states):
            reachable = reachable_states(arrays.transitions, state, n_actions)
            expected = not bool(arrays.rewards[reachable].max() < agent.explore_threshold * agent.rmax)
            assert agent._reaches_reward(state, agent.explore_threshold * agent.rmax) == expected
            assert agent._reaches_reward(state, agent.explore_threshold * agent.rmax) == expected  # remembered
            assert agent.check_policy(state) == (not expected)
            if not expected:  # the whole search was made: its states serve the exploration bonus
                np.testing.assert_array_equal(agent.reachable_states(state), reachable)
            answers.add(expected)
    assert answers == {True, False}


def test_check_policy_reads_a_models_rewards_of_any_layout_and_forgets_them_with_the_model():
    """A model's rewards that are not float64 in C order (a student's model) are searched as numpy compares them,
    and a new model (new arrays) is searched afresh, its answers and reachable states not mixed with the old."""
    from rldt_course.planning import reachable_states

    rng = np.random.default_rng(3)
    n_states, n_actions = 12, 3
    agent = RLDT(gym.spaces.Discrete(n_states), gym.spaces.Discrete(n_actions), rmax=20.0)
    threshold = agent.explore_threshold * agent.rmax  # 8.0: 7.9 is below it, also in float32
    for layout in ("float32", "fortran", "float64", "float32"):
        arrays = _random_model(rng, n_states, n_actions, 0.15)
        arrays.rewards = (arrays.rewards.astype(np.float32) if layout == "float32" else
                          np.asfortranarray(arrays.rewards) if layout == "fortran" else arrays.rewards)
        agent.model_arrays = lambda arrays=arrays: arrays
        for state in range(n_states):
            reachable = reachable_states(arrays.transitions, state, n_actions)
            expected = not bool(arrays.rewards[reachable].max() < threshold)
            assert agent.check_policy(state) == (not expected)
            if not expected:
                np.testing.assert_array_equal(agent.reachable_states(state), reachable)


def test_check_policy_asks_a_subclass_for_its_reachable_states():
    class OnlyHere(RLDT):
        def reachable_states(self, state):
            return np.array([state])

    rng = np.random.default_rng(0)
    arrays = _random_model(rng, 6, 2, 0.5)
    arrays.rewards[:] = -1.0
    arrays.rewards[5] = 20.0
    agent = OnlyHere(gym.spaces.Discrete(6), gym.spaces.Discrete(2), rmax=20.0)
    agent.model_arrays = lambda: arrays
    assert agent.check_policy(0) and not agent.check_policy(5)


def test_planning_tolerance_uses_the_largest_reward_of_the_planned_model():
    rng = np.random.default_rng(1)
    agent = RLDT(gym.spaces.Discrete(4), gym.spaces.Discrete(3), rmax=20.0)
    for _ in range(50):
        rewards = rng.choice([-3000.0, -5.0, 0.0, 1.0, 20.0, 2500.0], size=(4, 3))
        optimistic = rng.random((4, 3)) < rng.choice([0.0, 0.3]) if rng.random() < 0.7 else None
        optimism = float(rng.choice([0.5, 2000.0]))
        planned = rewards if optimistic is None else np.where(optimistic, optimism, rewards)
        expected = float(np.abs(planned).max(initial=0.0))
        assert agent._largest_reward(rewards, optimistic, optimism) == expected
        assert agent._largest_reward(rewards, optimistic, optimism) == expected  # remembered for these rewards



@pytest.mark.parametrize("rewards", [
    np.zeros((0, 2)), np.array([[-0.0, 0.0]]), np.array([[0.0, -3.5], [2.0, 1.0]]), np.array([[1.0, np.inf]]),
    np.array([[-np.inf, 2.0]]), np.array([[1.0, np.nan], [-np.nan, 3.0]]), np.array([[5e-324, -1e-320]]),
    np.array([[1e308, -1.7976931348623157e308]]), np.random.default_rng(2).normal(size=(729, 7)) * 100,
    np.asfortranarray(np.random.default_rng(3).normal(size=(729, 7))),  # (not C-ordered: numpy's answer)
])
def test_the_largest_reward_is_numpys_largest_magnitude_bit_for_bit(rewards):
    # (Compiled as a maximum of the magnitudes' bits: the same float, a zero's sign, infinities and NaN included.)
    agent = RLDT(gym.spaces.Discrete(max(len(rewards), 1)), gym.spaces.Discrete(rewards.shape[1]), rmax=20.0)
    found, expected = agent._largest_reward(rewards, None, 0.0), float(np.abs(rewards).max(initial=0.0))
    if expected != expected:
        assert found != found
    else:
        assert found == expected and np.signbit(found) == np.signbit(expected)

BLAS_CHILD = """
import hashlib
import gymnasium as gym
from rldt_course.agents import RLDT
from rldt_course.experiments import make_agent, run_episode, trial_seeds

env = gym.make("rldt_course/PenaltyKickTable-v0", ball_offset_mm=None)
env_seed, agent_seed = trial_seeds(0, 0)  # experiment 2's trial 0, as run_trial seeds it
agent = make_agent(RLDT, env, agent_seed)
for episode in range(1500):
    run_episode(env, agent, seed=env_seed if episode == 0 else None)
print(hashlib.sha256(agent.model_arrays().rewards.tobytes() + agent.q_.tobytes()).hexdigest())
"""


@pytest.mark.slow
@pytest.mark.skipif(platform.machine().lower() not in ("x86_64", "amd64"), reason="OpenBLAS's x86-64 kernels")
def test_rldt_gives_the_same_numbers_whichever_blas_kernel_runs():
    """The same seed gives the same model and Q on any machine: the model's mean rewards are summed in a fixed
    order, not by BLAS, whose kernels (with or without fused multiply-adds) round differently.  An SSE3 kernel
    (OPENBLAS_CORETYPE=Prescott) against this machine's own: on an AVX2 machine experiment 2's trial 0 differed."""
    package_parent = str(Path(rldt_course.__file__).resolve().parent.parent)
    digests = set()
    for core in (None, "Prescott"):
        env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_CORETYPE"}
        env["PYTHONPATH"] = package_parent + os.pathsep + env.get("PYTHONPATH", "")
        if core:
            env["OPENBLAS_CORETYPE"] = core
        done = subprocess.run([sys.executable, "-c", BLAS_CHILD], env=env, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr[-2000:]
        digests.add(done.stdout.split()[-1])
    assert len(digests) == 1, "RL-DT's rewards or Q differ with the BLAS kernel"


def _act_trace(env_id, env_kwargs, n_episodes, plain, seed=3):
    """Actions, modes and the final Q of RL-DT run with act's plain path on or off (the general path)."""
    env = gym.make(env_id, **env_kwargs)
    agent = make(RLDT, env, seed)
    if not plain:
        agent._plain_act_path = lambda: False  # (an agent's own method: act asks it, and takes the general path)
    actions = []
    for episode in range(n_episodes):
        observation, _ = env.reset(seed=seed * 1000 + episode)
        while True:
            action = agent.act(observation)
            actions.append(action)
            next_observation, reward, terminated, truncated, _ = env.step(action)
            agent.observe(observation, action, reward, next_observation, terminated, truncated)
            observation = next_observation
            if terminated or truncated:
                break
    return actions, agent.mode_history_, agent.q_, agent


@pytest.mark.parametrize("env_id, env_kwargs, n_episodes", [
    ("rldt_course/PenaltyKickTable-v0", {"ball_offset_mm": None}, 120),
    ("rldt_course/GridWorld-v0", {}, 25),
])
def test_rldt_plain_act_path_acts_and_plans_as_the_general_path(env_id, env_kwargs, n_episodes):
    plain_actions, plain_modes, plain_q, agent = _act_trace(env_id, env_kwargs, n_episodes, plain=True)
    actions, modes, q, _ = _act_trace(env_id, env_kwargs, n_episodes, plain=False)
    assert agent._plain_act_path() and EXPLORATION in modes and EXPLOITATION in modes
    assert plain_actions == actions and plain_modes == modes
    np.testing.assert_array_equal(plain_q, q)


def _tree_texts(agent):
    model = agent.model_
    return [tree.to_text() for tree in (*model.feature_trees_, model.reward_tree_, model.termination_tree_)]


@pytest.mark.parametrize("relative_effects", [True, False])
def test_rldt_plain_observe_path_counts_and_learns_as_the_general_path(relative_effects):
    # observe's plain path counts the visit in the trees' compiled add (TreeModel.add_counted); the general path
    # counts it in Python and calls update_model.  Same experiences: the same visits, trees, CH and actions.
    env = gym.make("rldt_course/PenaltyKickTable-v0", ball_offset_mm=None)
    traces = []
    for plain in (True, False):
        agent = RLDT(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward, seed=3,
                     relative_effects=relative_effects)
        calls = {"update_model": 0}
        if not plain:  # (update_model replaced on the agent: observe takes the general path, and calls it)
            def counted(*arguments, _update=agent.update_model):
                calls["update_model"] += 1
                return _update(*arguments)
            agent.update_model = counted
        else:  # (the compiled count: every add but the trees' first, which update_model makes)
            def counting(*arguments, _add=agent.model_.add_counted):
                changed = _add(*arguments)
                calls["add_counted"] = calls.get("add_counted", 0) + (changed is not None)
                return changed
            agent.model_.add_counted = counting
        assert agent._plain_observe_path() == plain
        changes, actions, steps = [], [], 0
        for episode in range(80):
            observation, _ = env.reset(seed=episode)
            while True:
                action = agent.act(observation)
                actions.append(action)
                next_observation, reward, terminated, truncated, _ = env.step(action)
                agent.observe(observation, action, reward, next_observation, terminated, truncated)
                changes.append(agent._model_changed)
                steps += 1
                observation = next_observation
                if terminated or truncated:
                    break
        assert agent.visits_.sum() == steps == agent.model_.n_experiences_
        assert calls["update_model"] == (0 if plain else steps)
        if plain:
            assert steps - 2 <= calls["add_counted"] < steps
        traces.append((actions, changes, agent.visits_.copy(), _tree_texts(agent)))
    (plain_actions, plain_changes, plain_visits, plain_trees), (actions, changes_, visits, trees) = traces
    assert plain_actions == actions and plain_changes == changes_ and plain_trees == trees
    np.testing.assert_array_equal(plain_visits, visits)
    assert any(plain_changes) and not all(plain_changes)


def test_rldt_observe_takes_the_general_path_for_visits_it_cannot_count_compiled_or_a_replaced_model_add(monkeypatch):
    env = gym.make("rldt_course/PenaltyKickTable-v0", ball_offset_mm=None)
    agent = make(RLDT, env, seed=1)
    for episode in range(5):
        run_episode(env, agent, seed=episode)
    assert agent._plain_observe_path()
    counted = agent.visits_.sum()
    agent.visits_ = np.asfortranarray(agent.visits_)  # (not C-ordered: the compiled call would count it wrong)
    assert not agent._plain_observe_path()
    steps = run_episode(env, agent, seed=50).steps
    assert agent.visits_.sum() == counted + steps == agent.model_.n_experiences_
    agent.visits_ = np.ascontiguousarray(agent.visits_)
    assert agent._plain_observe_path()
    from rldt_course.models import TreeModel
    added = []
    original = TreeModel.add

    def add(model, *arguments):
        added.append(arguments)
        return original(model, *arguments)
    monkeypatch.setattr(TreeModel, "add", add)  # (a replaced add is called, as update_model calls it)
    assert not agent._plain_observe_path()
    steps = run_episode(env, agent, seed=51).steps
    assert len(added) == steps and agent.visits_.sum() == agent.model_.n_experiences_


def test_an_rldt_agent_copied_or_pickled_mid_run_acts_as_the_original():
    # The compiled act and the trees' kept routings call compiled code found for their arrays' types
    # (jit.entry_point): a copy finds its own and goes on as the original does, with the same actions and values.
    import copy
    import pickle

    env = gym.make("rldt_course/PenaltyKickTable-v0", ball_offset_mm=None)
    agent = make(RLDT, env, seed=4)
    for episode in range(60):
        run_episode(env, agent, seed=episode)
    trees = [*agent.model_.feature_trees_, agent.model_.reward_tree_, agent.model_.termination_tree_]
    assert agent._compiled_act._calls and any(tree._routed._refresh_call is not None for tree in trees)
    twins = [copy.deepcopy(agent), pickle.loads(pickle.dumps(agent))]
    assert all(not twin._compiled_act._calls for twin in twins)
    traces = []
    for learner in (agent, *twins):
        rewards = [run_episode(env, learner, seed=1000 + episode).reward for episode in range(40)]
        traces.append((rewards, learner.mode_history_[-200:], learner.q_.copy()))
    for rewards, modes, q in traces[1:]:
        assert rewards == traces[0][0] and modes == traces[0][1]
        np.testing.assert_array_equal(q, traces[0][2])


def test_rldt_values_are_read_only_and_changed_in_place_are_planned_from():
    # The planner hands its values out read-only and then resumes from them without comparing them with its own:
    # values made writeable and changed in place are read as they are (as new values given as a new array are), on
    # the compiled act and on the Python steps.
    import copy

    env = gym.make("rldt_course/PenaltyKickTable-v0", ball_offset_mm=None)
    plain, general = make(RLDT, env, seed=3), make(RLDT, env, seed=3)
    general.compute_values = general.compute_values  # (replaced on the agent: its act takes the Python steps)
    assert plain._plain_act_path() and not general._plain_act_path()
    for learner in (plain, general):
        for episode in range(30):
            run_episode(env, learner, seed=episode)
        assert not learner.q_.flags.writeable and learner.q_values(env.reset(seed=0)[0]).flags.writeable
        with pytest.raises(ValueError, match="read-only"):
            learner.q_[0, 0] = 0.0
    given = copy.deepcopy(plain)
    given.q_ = given.q_ * 0.5  # (a new array: not the planner's)
    for learner in (plain, general):
        learner.q_.flags.writeable = True
        learner.q_ *= 0.5  # (in place: the same array)
    traces = []
    for learner in (plain, general, given):
        learner.compute_values()  # (a plan now, from the values as they are)
        rewards = [run_episode(env, learner, seed=100 + episode).reward for episode in range(30)]
        traces.append((rewards, learner.mode_history_, learner.q_.copy()))
    for trace in traces[1:]:
        assert trace[:2] == traces[0][:2]
        np.testing.assert_array_equal(trace[2], traces[0][2])


def test_rldt_values_a_caller_keeps_never_change_and_the_others_are_written_again():
    # The compiled act writes its next solve into the array of the values it replaces when nothing else holds
    # that array: values a caller kept (a notebook plotting agent.q_ over time) stay as they were, read-only.
    env = gym.make("rldt_course/PenaltyKickTable-v0", ball_offset_mm=None)
    keeping, letting_go = make(RLDT, env, seed=5), make(RLDT, env, seed=5)
    kept, written_again = [], 0
    for episode in range(40):
        for learner in (keeping, letting_go):
            observation, _ = env.reset(seed=episode)
            while True:
                last_id = id(learner.q_)  # (its id only: a name for it would hold it)
                action = learner.act(observation)
                if learner is keeping and (not kept or kept[-1][0] is not learner.q_):
                    kept.append((learner.q_, learner.q_.copy()))
                if learner is letting_go and id(learner.q_) != last_id:  # a solve: the last values' array kept?
                    written_again += id(learner._compiled_act._next_q) == last_id
                next_observation, reward, terminated, truncated, _ = env.step(action)
                learner.observe(observation, action, reward, next_observation, terminated, truncated)
                observation = next_observation
                if terminated or truncated:
                    break
    assert keeping._plain_act_path() and len(kept) > 50 and written_again > 50
    assert len({id(q) for q, _ in kept}) == len(kept)  # every solve wrote a new array: each one is still held
    for q, values in kept:
        assert not q.flags.writeable
        np.testing.assert_array_equal(q, values)
    np.testing.assert_array_equal(keeping.q_, letting_go.q_)  # the same values either way
    assert keeping.mode_history_ == letting_go.mode_history_


@pytest.mark.parametrize("dtype", [np.int64, pytest.param(np.int32, marks=pytest.mark.slow)])  # (int32: a compile)
def test_rldt_visits_replaced_by_another_array_are_read_from_it(dtype):
    # The compiled act's code is kept for the agent's visits array; a new one (even of another integer type) is
    # typed again, not read as the old one's type.
    env = gym.make("rldt_course/GridWorld-v0")
    agent, twin = make(RLDT, env, seed=2), make(RLDT, env, seed=2)
    for episode in range(3):
        run_episode(env, agent, seed=episode)
        run_episode(env, twin, seed=episode)
    twin.visits_ = twin.visits_.astype(dtype)
    for episode in range(3, 8):
        assert run_episode(env, agent, seed=episode).reward == run_episode(env, twin, seed=episode).reward
    np.testing.assert_array_equal(agent.q_, twin.q_)
    assert twin._compiled_act._calls_for[2] is twin.visits_


def test_rldt_act_asks_methods_replaced_on_the_agent_or_the_class(monkeypatch):
    env = gym.make("rldt_course/GridWorld-v0")
    agent = make(RLDT, env)
    assert agent._plain_act_path()
    calls = []
    compute_values = agent.compute_values
    agent.compute_values = lambda bonus=None: (calls.append(bonus), compute_values(bonus))
    assert not agent._plain_act_path()
    run_episode(env, agent, seed=0)
    assert calls
    del agent.compute_values
    assert agent._plain_act_path()
    checked = []
    check_policy = RLDT.check_policy
    monkeypatch.setattr(RLDT, "check_policy", lambda self, state: (checked.append(state), check_policy(self, state))[1])
    assert not agent._plain_act_path()
    run_episode(env, agent, seed=1)
    assert checked
    assert not make(RLDT, env, known_threshold=2)._plain_act_path()
    assert not make(RLDT, env, exploration="r-max")._plain_act_path()


def test_rldt_act_takes_the_python_steps_when_any_method_of_the_compiled_path_is_replaced(monkeypatch):
    from rldt_course.agents.rldt import _ACT_PATH

    env = gym.make("rldt_course/GridWorld-v0")
    agent = make(RLDT, env)
    for name in _ACT_PATH:  # each one the compiled act does the work of, on the agent and on the class
        setattr(agent, name, getattr(agent, name))
        assert not agent._plain_act_path(), name
        delattr(agent, name)
        assert agent._plain_act_path()
        with monkeypatch.context() as patched:
            patched.setattr(RLDT, name, lambda self, *args, **kwargs: None)
            assert not agent._plain_act_path(), name
    assert agent._plain_act_path()


def test_untied_greedy_action_is_greedy_actions_choice_or_leaves_it_the_draw():
    from rldt_course.agents.action_selection import greedy_action
    from rldt_course.agents.compiled_act import _untied_greedy

    rng = np.random.default_rng(5)
    for _ in range(500):
        n_actions = int(rng.integers(1, 5))
        row = rng.choice([0.0, -0.0, 1.0, 1.0 + 5e-10, 1.0 - 2e-9, 3.5, -np.inf, np.inf, np.nan], size=n_actions)
        q = np.concatenate([rng.random(n_actions), row, rng.random(n_actions)])
        chosen = _untied_greedy(q, 1, n_actions)
        values = row.tolist()
        if chosen >= 0:
            assert greedy_action(row, np.random.default_rng(0)) == chosen
            assert sum(v >= max(values) - 1e-9 for v in values) == 1
        else:  # a tie, or a NaN: greedy_action draws (or refuses)
            assert any(v != v for v in values) or sum(v >= max(values) - 1e-9 for v in values) > 1
