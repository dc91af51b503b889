"""Value iteration (eqs. 1 and 2) against a plain reference loop, and its input checks."""

import numpy as np
import pytest
import scipy.sparse as sparse
from hypothesis import given, settings, strategies as st

from rldt_course.planning import value_iteration


def reference_value_iteration(transitions, rewards, gamma, sweeps=3000):
    """Eq. 1 written as the textbook triple loop, run long enough to converge."""
    n_states, n_actions = rewards.shape
    q = np.zeros((n_states, n_actions))
    for _ in range(sweeps):
        new_q = np.zeros_like(q)
        for s in range(n_states):
            for a in range(n_actions):
                future = sum(transitions[s, a, s2] * max(q[s2]) for s2 in range(n_states))
                new_q[s, a] = rewards[s, a] + gamma * future
        if np.max(np.abs(new_q - q)) < 1e-10:
            return new_q
        q = new_q
    return q


def random_mdp(rng, n_states, n_actions, terminal_mass):
    transitions = rng.random((n_states, n_actions, n_states)) * (rng.random((n_states, n_actions, n_states)) < 0.5)
    transitions += 1e-3
    transitions /= transitions.sum(axis=2, keepdims=True)
    transitions *= 1.0 - terminal_mass * rng.random((n_states, n_actions, 1))
    rewards = rng.normal(size=(n_states, n_actions))
    return transitions, rewards


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), n_states=st.integers(1, 6), n_actions=st.integers(1, 3),
       gamma=st.sampled_from([0.0, 0.5, 0.9]), terminal_mass=st.sampled_from([0.0, 0.3]))
def test_value_iteration_matches_reference_loop(seed, n_states, n_actions, gamma, terminal_mass):
    rng = np.random.default_rng(seed)
    transitions, rewards = random_mdp(rng, n_states, n_actions, terminal_mass)
    q, policy = value_iteration(transitions, rewards, gamma=gamma, tolerance=1e-10)
    expected = reference_value_iteration(transitions, rewards, gamma)
    np.testing.assert_allclose(q, expected, atol=1e-6)
    np.testing.assert_array_equal(q[np.arange(n_states), policy], q.max(axis=1))  # eq. 2


def test_dense_and_sparse_forms_agree_at_the_paper_gamma():
    rng = np.random.default_rng(3)
    transitions, rewards = random_mdp(rng, 30, 3, terminal_mass=0.1)
    dense_q, dense_policy = value_iteration(transitions, rewards)
    sparse_q, sparse_policy = value_iteration(sparse.csr_matrix(transitions.reshape(90, 30)), rewards)
    np.testing.assert_allclose(dense_q, sparse_q, atol=1e-8)
    np.testing.assert_array_equal(dense_policy, sparse_policy)
    # The fixed point satisfies eq. 1 with gamma = 0.99.
    values = dense_q.max(axis=1)
    np.testing.assert_allclose(dense_q, rewards + 0.99 * transitions @ values, atol=1e-4)


def test_terminal_transitions_have_no_future():
    # Two states; in state 0 action 0 ends the episode with reward 1, action 1 loops with reward 0.5.
    transitions = np.zeros((2, 2, 2))
    transitions[0, 1, 0] = 1.0
    transitions[1, :, 1] = 1.0
    rewards = np.array([[1.0, 0.5], [0.0, 0.0]])
    q, policy = value_iteration(transitions, rewards, gamma=0.9, tolerance=1e-12)
    assert q[0, 0] == pytest.approx(1.0)
    assert q[0, 1] == pytest.approx(0.5 / (1 - 0.9))  # looping forever beats ending: 5.0
    assert policy[0] == 1


def test_terminals_argument_scales_the_continuing_mass():
    transitions = np.zeros((1, 1, 1))
    transitions[0, 0, 0] = 1.0
    rewards = np.ones((1, 1))
    q, _ = value_iteration(transitions, rewards, np.array([[0.5]]), gamma=0.9, tolerance=1e-12)
    # Q = 1 + 0.9 * 0.5 * Q  =>  Q = 1 / 0.55
    assert q[0, 0] == pytest.approx(1 / 0.55)


def test_warm_start_reaches_the_same_values():
    rng = np.random.default_rng(0)
    transitions, rewards = random_mdp(rng, 20, 2, 0.2)
    cold, _ = value_iteration(transitions, rewards, tolerance=1e-10)
    warm, _ = value_iteration(transitions, rewards, tolerance=1e-10, initial_q=cold + 1.0)
    np.testing.assert_allclose(cold, warm, atol=1e-6)


@pytest.mark.parametrize("bad, message", [
    (dict(transitions=np.ones((2, 2, 3))), "dense transitions must have shape"),
    (dict(transitions=sparse.csr_matrix(np.ones((3, 2)))), "sparse transitions must have shape"),
    (dict(transitions=np.full((2, 2, 2), 0.9)), "sums to 1.8 > 1"),
    (dict(transitions=-np.ones((2, 2, 2)) / 4), "non-negative"),
    (dict(gamma=1.0), "gamma=1.0 is outside"),
    (dict(rewards=np.zeros(4)), "rewards must have shape"),
])
def test_bad_models_get_clear_errors(bad, message):
    arguments = dict(transitions=np.full((2, 2, 2), 0.5), rewards=np.zeros((2, 2)))
    arguments.update(bad)
    gamma = arguments.pop("gamma", 0.99)
    with pytest.raises(ValueError, match=message):
        value_iteration(arguments["transitions"], arguments["rewards"], gamma=gamma)


def reference_jacobi(matrix, rewards, gamma, tolerance, initial_q):
    """Full Jacobi sweeps with scipy's product, as value iteration was first written: the exactness reference."""
    n_states, n_actions = rewards.shape
    q = initial_q.reshape(-1).copy()
    flat_rewards = rewards.reshape(-1)
    while True:
        values = q.reshape(n_states, n_actions).max(axis=1)
        new_q = flat_rewards + gamma * (matrix @ values)
        change = np.abs(new_q - q).max()
        q = new_q
        if change < tolerance:
            return q.reshape(n_states, n_actions)


@pytest.mark.parametrize("seed", range(6))
def test_compiled_sweeps_are_bit_identical_to_full_scipy_sweeps(seed):
    rng = np.random.default_rng(seed)
    n_states, n_actions = int(rng.integers(5, 300)), int(rng.integers(1, 4))
    transitions, rewards = random_mdp(rng, n_states, n_actions, float(rng.choice([0.01, 0.05, 0.3])))
    matrix = sparse.csr_matrix(transitions.reshape(n_states * n_actions, n_states) * 0.97)
    initial = rng.normal(size=(n_states, n_actions)) if seed % 2 else np.zeros((n_states, n_actions))
    expected = reference_jacobi(matrix, rewards, 0.99, 1e-8, initial)
    got, _ = value_iteration(matrix, rewards, gamma=0.99, tolerance=1e-8, initial_q=initial)
    np.testing.assert_array_equal(got, expected)  # bit for bit, not approximately


def test_a_warm_start_after_a_small_change_is_bit_identical_too():
    rng = np.random.default_rng(7)
    transitions, rewards = random_mdp(rng, 400, 3, 0.01)
    matrix = sparse.csr_matrix(transitions.reshape(1200, 400) * 0.95)
    solved, _ = value_iteration(matrix, rewards, tolerance=1e-9)
    rewards = rewards.copy()
    rewards[17, 1] += 3.0  # one state-action changed: the sweeps touch only what it reaches
    expected = reference_jacobi(matrix, rewards, 0.99, 1e-9, solved)
    got, _ = value_iteration(matrix, rewards, tolerance=1e-9, initial_q=solved)
    np.testing.assert_array_equal(got, expected)


def test_optimistic_mask_values_state_actions_like_with_optimism():
    from rldt_course.models import ModelArrays, with_optimism
    from rldt_course.planning import solve

    rng = np.random.default_rng(3)
    transitions, rewards = random_mdp(rng, 60, 3, 0.1)
    matrix = sparse.csr_matrix(transitions.reshape(180, 60) * 0.9)
    optimistic = rng.random((60, 3)) < 0.1
    arrays = with_optimism(ModelArrays(matrix, rewards, np.zeros_like(rewards)), optimistic, 500.0)
    expected, _ = value_iteration(arrays.transitions, arrays.rewards, tolerance=1e-9)
    got = solve(matrix, rewards, tolerance=1e-9, optimistic=optimistic, optimistic_value=500.0)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)
    assert (got[optimistic] == 500.0).all()


@pytest.mark.slow
def test_rldt_exploration_planning_agrees_with_the_optimistic_model_on_captured_problems():
    """RL-DT gives its exploration bonus to the compiled sweeps as a mask; planning on the model
    ``with_optimism`` builds (whose rows scipy's product lists backwards) must give the same greedy
    actions in every state of every problem a seeded trial plans, and values equal to rounding."""
    import gymnasium as gym

    import rldt_course  # noqa: F401
    from rldt_course.agents import RLDT
    from rldt_course.agents.rldt import RELATIVE_TOLERANCE
    from rldt_course.experiments import run_episode
    from rldt_course.models import with_optimism

    env = gym.make("rldt_course/PenaltyKickTable-v0", ball_offset_mm=None)
    agent = RLDT(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward, seed=2)
    captured = []
    compute_values = agent.compute_values

    def capture(bonus=None):
        arrays, initial = agent.model_arrays(), agent.q_.copy()
        compute_values(bonus)
        if bonus is not None and bonus.any():
            captured.append((arrays, bonus.copy(), initial, agent.q_.copy()))

    agent.compute_values = capture
    for episode in range(60):
        run_episode(env, agent, seed=episode)
    assert len(captured) > 10
    value = agent.rmax / (1 - agent.gamma)
    for arrays, bonus, initial, planned in captured:
        optimistic = with_optimism(arrays, bonus, value)
        tolerance = RELATIVE_TOLERANCE * max(1.0, float(np.abs(optimistic.rewards).max()))
        reference, _ = value_iteration(optimistic.transitions, optimistic.rewards, gamma=agent.gamma,
                                       tolerance=tolerance, initial_q=initial)
        np.testing.assert_allclose(planned, reference, rtol=1e-12, atol=1e-9)
        ties = lambda q: q >= q.max(axis=1, keepdims=True) - 1e-9  # noqa: E731  (greedy_action's ties)
        np.testing.assert_array_equal(ties(planned), ties(reference))


def reference_sweeps(matrix, rewards, gamma, tolerance, initial_q, fixed, fixed_value, max_iterations=100_000):
    """Full Jacobi sweeps with scipy's product, fixed rows worth ``fixed_value``: (Q, number of sweeps)."""
    n_states, n_actions = rewards.shape
    q = initial_q.reshape(-1).copy()
    flat_rewards, flat_fixed = rewards.reshape(-1), fixed.reshape(-1)
    for sweep in range(1, max_iterations + 1):
        values = q.reshape(n_states, n_actions).max(axis=1)
        new_q = flat_rewards + gamma * (matrix @ values)
        new_q[flat_fixed] = fixed_value
        change = np.abs(new_q - q).max()
        q = new_q
        if change < tolerance:
            return q, sweep
    return q, max_iterations + 1


def masked_problem(seed):
    """A model shaped like R-MAX's early on: most state-actions unknown (fixed, optimistic), some ending
    the episode (no successors), the known ones leading to one to three states (cycles among them):
    a warm start from higher values decays slowly, few values moving per sweep towards the end."""
    rng = np.random.default_rng(seed)
    n_states, n_actions = int(rng.integers(20, 200)), 3
    n_rows = n_states * n_actions
    successors = rng.integers(1, 4, size=n_rows) * (rng.random(n_rows) >= 0.2)  # 0: always ends the episode
    rows = np.repeat(np.arange(n_rows), successors)
    columns = rng.integers(n_states, size=rows.size)
    probabilities = rng.random(rows.size) + 0.1
    probabilities *= 0.97 / np.bincount(rows, probabilities, minlength=n_rows)[rows]
    matrix = sparse.csr_matrix((probabilities, (rows, columns)), shape=(n_rows, n_states))
    rewards = rng.normal(size=(n_states, n_actions))
    fixed = rng.random((n_states, n_actions)) < rng.choice([0.1, 0.4, 0.8])
    initial = rng.normal(size=(n_states, n_actions)) * 50.0 + (100.0 if seed % 2 else 0.0)
    return matrix, rewards, fixed, initial


@pytest.mark.parametrize("seed", range(12))
def test_both_sweep_kernels_are_bit_identical_to_full_sweeps_with_a_fixed_mask(seed):
    from rldt_course.planning import _every_row_sweeps, _live_row_sweeps, bellman_sweeps

    matrix, rewards, fixed, initial = masked_problem(seed)
    n_actions = rewards.shape[1]
    expected, expected_sweeps = reference_sweeps(matrix, rewards, 0.99, 1e-7, initial, fixed, 300.0)
    for kernel in (bellman_sweeps, _every_row_sweeps, _live_row_sweeps):
        q = initial.reshape(-1).copy()
        sweeps = kernel(matrix.indptr, matrix.indices, matrix.data, rewards.reshape(-1), n_actions, 0.99, 1e-7,
                        100_000, q, fixed.reshape(-1), 300.0)
        assert sweeps == expected_sweeps, kernel
        np.testing.assert_array_equal(q, expected)  # bit for bit


@pytest.mark.parametrize("seed", range(4))
def test_both_sweep_kernels_are_exact_after_a_small_change_to_a_solved_model(seed):
    """The warm start R-MAX plans from: one state-action became known (no longer fixed) in a solved model."""
    from rldt_course.planning import _every_row_sweeps, _live_row_sweeps

    matrix, rewards, fixed, initial = masked_problem(seed)
    n_actions = rewards.shape[1]
    solved, _ = reference_sweeps(matrix, rewards, 0.99, 1e-9, initial, fixed, 300.0)
    fixed = fixed.copy()
    changed = np.flatnonzero(fixed.reshape(-1) & (np.diff(matrix.indptr) > 0))[:1]
    fixed.reshape(-1)[changed] = False
    expected, expected_sweeps = reference_sweeps(matrix, rewards, 0.99, 1e-9, solved, fixed, 300.0)
    for kernel in (_every_row_sweeps, _live_row_sweeps):
        q = solved.copy()
        sweeps = kernel(matrix.indptr, matrix.indices, matrix.data, rewards.reshape(-1), n_actions, 0.99, 1e-9,
                        100_000, q, fixed.reshape(-1), 300.0)
        assert sweeps == expected_sweeps
        np.testing.assert_array_equal(q, expected)


@pytest.mark.parametrize("max_iterations", [0, 1, 2, 7])
def test_sweep_kernels_that_run_out_of_sweeps_say_so_and_keep_the_last_sweep(max_iterations):
    from rldt_course.planning import _every_row_sweeps, _live_row_sweeps

    matrix, rewards, fixed, initial = masked_problem(1)
    n_actions = rewards.shape[1]
    expected, expected_sweeps = reference_sweeps(matrix, rewards, 0.99, 0.0, initial, fixed, 300.0,
                                                 max_iterations=max_iterations)
    assert expected_sweeps == max_iterations + 1
    for kernel in (_every_row_sweeps, _live_row_sweeps):
        q = initial.reshape(-1).copy()
        sweeps = kernel(matrix.indptr, matrix.indices, matrix.data, rewards.reshape(-1), n_actions, 0.99, 0.0,
                        max_iterations, q, fixed.reshape(-1), 300.0)
        assert sweeps == max_iterations + 1
        np.testing.assert_array_equal(q, expected)


def test_the_live_row_kernel_handles_models_without_a_mask_or_without_live_rows():
    from rldt_course.planning import _live_row_sweeps

    rng = np.random.default_rng(5)
    transitions, rewards = random_mdp(rng, 50, 2, 0.1)
    matrix = sparse.csr_matrix(transitions.reshape(100, 50) * 0.9)
    initial = rng.normal(size=(50, 2))
    no_mask = np.zeros(0, dtype=np.bool_)
    expected, expected_sweeps = reference_sweeps(matrix, rewards, 0.99, 1e-8, initial, np.zeros((50, 2), bool), 0.0)
    q = initial.reshape(-1).copy()
    assert _live_row_sweeps(matrix.indptr, matrix.indices, matrix.data, rewards.reshape(-1), 2, 0.99, 1e-8, 100_000,
                            q, no_mask, 0.0) == expected_sweeps
    np.testing.assert_array_equal(q, expected)
    everything_fixed = np.ones(100, dtype=np.bool_)  # no live row at all: one sweep moves every value there
    q = initial.reshape(-1).copy()
    assert _live_row_sweeps(matrix.indptr, matrix.indices, matrix.data, rewards.reshape(-1), 2, 0.99, 1e-8, 100_000,
                            q, everything_fixed, 7.0) == 2
    assert (q == 7.0).all()


def test_solve_on_csr_arrays_is_solve_on_the_matrix():
    from rldt_course.planning import solve, solve_arrays

    matrix, rewards, fixed, initial = masked_problem(3)
    expected = solve(matrix, rewards, tolerance=1e-9, initial_q=initial, optimistic=fixed, optimistic_value=300.0)
    got = solve_arrays(matrix.indptr, matrix.indices, matrix.data, rewards, tolerance=1e-9, initial_q=initial,
                       optimistic=fixed, optimistic_value=300.0)
    np.testing.assert_array_equal(got, expected)
    assert not np.shares_memory(got, initial)  # the warm start is left as it was
    with pytest.raises(RuntimeError, match="did not converge"):
        solve_arrays(matrix.indptr, matrix.indices, matrix.data, rewards, tolerance=0.0, max_iterations=3)


@pytest.mark.parametrize("ending", [0.2, 0.7])
def test_value_iteration_with_a_mask_is_exact_whatever_share_of_rows_end_the_episode(ending):
    """With few fixed rows, the rows that end the episode decide which kernel runs: both give full sweeps' numbers."""
    from rldt_course.planning import bellman_sweeps

    matrix, rewards, _, initial = masked_problem(6)
    rng = np.random.default_rng(8)
    dense = matrix.toarray()
    dense[rng.random(dense.shape[0]) < ending] = 0.0
    matrix = sparse.csr_matrix(dense)
    fixed = rng.random(rewards.shape) < 0.05
    expected, expected_sweeps = reference_sweeps(matrix, rewards, 0.99, 1e-8, initial, fixed, 300.0)
    q = initial.reshape(-1).copy()
    assert bellman_sweeps(matrix.indptr, matrix.indices, matrix.data, rewards.reshape(-1), rewards.shape[1], 0.99,
                          1e-8, 100_000, q, fixed.reshape(-1), 300.0) == expected_sweeps
    np.testing.assert_array_equal(q, expected)


def test_reaches_reward_answers_the_max_over_the_reachable_states():
    """CHECK-POLICY's test by the stopped search equals max R over reachable_states, NaN included."""
    from rldt_course.planning import reachable_states, reaches_reward

    rng = np.random.default_rng(4)
    for _ in range(30):
        n_states, n_actions = int(rng.integers(2, 12)), int(rng.integers(1, 4))
        dense = (rng.random((n_states * n_actions, n_states)) < 0.15) * rng.random((n_states * n_actions, n_states))
        matrix = sparse.csr_matrix(dense)
        rewards = rng.normal(size=(n_states, n_actions))
        if rng.random() < 0.2:
            rewards[rng.integers(n_states), rng.integers(n_actions)] = np.nan
        for state in range(n_states):
            reachable = reachable_states(matrix, state, n_actions)
            threshold = float(rng.normal())
            seen = np.zeros(n_states, dtype=bool)
            answer = reaches_reward(matrix, rewards, state, threshold, seen)
            assert answer == (not rewards[reachable].max() < threshold)
            if not answer:  # the search went everywhere it could
                assert np.array_equal(np.flatnonzero(seen), reachable)


def _changed_model(rng, matrix, n_changes):
    """``matrix`` with ``n_changes`` random rows made again (new successors, some left without): (matrix, rows)."""
    dense = matrix.toarray()
    n_rows, n_states = dense.shape
    rows = np.unique(rng.integers(n_rows, size=n_changes))
    for row in rows:
        dense[row] = 0.0
        if rng.random() < 0.8:
            successors = rng.integers(n_states, size=int(rng.integers(1, 4)))
            dense[row, successors] = rng.random(len(successors)) + 0.1
            dense[row] *= float(rng.uniform(0.5, 0.99)) / dense[row].sum()
    return sparse.csr_matrix(dense), rows


@pytest.mark.parametrize("seed", range(10))
def test_resumed_value_iteration_is_bit_identical_to_full_sweeps_through_a_run_of_changes(seed):
    """Each solve resumes from the last (its first sweep only the changed rows and the rows whose successors'
    values moved after the last sweep read them): the values and the number of sweeps must be those of full
    sweeps from the same warm start, through changes of rows, rewards, the fixed mask, its value and the tolerance."""
    from rldt_course.planning import ResumedValueIteration

    rng = np.random.default_rng(seed)
    matrix, rewards, fixed, initial = masked_problem(seed)
    n_states, n_actions = rewards.shape
    planner = ResumedValueIteration(n_states, n_actions)
    q, fixed_value, tolerance = initial, 300.0, 1e-7
    previous, changed_rows = None, None
    for step in range(40):
        mask = fixed if step % 3 else None
        expected, expected_sweeps = reference_sweeps(matrix, rewards, 0.99, tolerance, q,
                                                     mask if mask is not None else np.zeros_like(fixed), fixed_value)
        got = planner.solve(matrix, rewards, gamma=0.99, tolerance=tolerance, initial_q=q, optimistic=mask,
                            optimistic_value=fixed_value, changed_rows=changed_rows, changed_from=previous)
        np.testing.assert_array_equal(got.reshape(-1), expected)  # bit for bit
        assert planner.sweeps_ == expected_sweeps
        q = got
        # The next model: a few rows made again, now and then new rewards, another mask, value or tolerance.
        previous = matrix
        matrix, changed_rows = _changed_model(rng, matrix, int(rng.choice([0, 1, 2, 5, 40])))
        if rng.random() < 0.3:
            rewards = rewards.copy()
            rewards[rng.integers(n_states), rng.integers(n_actions)] += float(rng.normal())
        if rng.random() < 0.3:
            fixed = fixed ^ (rng.random(fixed.shape) < 0.02)
        if rng.random() < 0.1:
            fixed_value = float(rng.choice([300.0, 250.0, -0.0, 0.0]))
        if rng.random() < 0.1:
            tolerance = float(rng.choice([1e-7, 1e-5, 1e-9]))


def test_resumed_value_iteration_starts_afresh_when_it_cannot_resume():
    """A warm start other than the last solve's Q, a matrix that is not the one the changes are from, a changed
    gamma, a solve that ran out of sweeps: each time every row is swept again, and the numbers stay exact."""
    from rldt_course.planning import ResumedValueIteration

    rng = np.random.default_rng(11)
    matrix, rewards, fixed, initial = masked_problem(2)
    n_states, n_actions = rewards.shape
    no_mask = np.zeros_like(fixed)
    planner = ResumedValueIteration(n_states, n_actions)
    solved = planner.solve(matrix, rewards, tolerance=1e-8, initial_q=initial, changed_from=None)

    def check(got, matrix, initial, gamma=0.99):
        expected, sweeps = reference_sweeps(matrix, rewards, gamma, 1e-8, initial, no_mask, 0.0)
        np.testing.assert_array_equal(got.reshape(-1), expected)
        assert planner.sweeps_ == sweeps

    other = solved + rng.normal(size=solved.shape) * 1e-3  # a warm start the planner did not hand out
    check(planner.solve(matrix, rewards, tolerance=1e-8, initial_q=other, changed_rows=[], changed_from=matrix),
          matrix, other)
    solved = planner.solve(matrix, rewards, tolerance=1e-8, initial_q=solved, changed_from=matrix)
    changed, rows = _changed_model(rng, matrix, 5)
    unrelated = sparse.csr_matrix(matrix.toarray())  # equal, but not the matrix last solved: no account of changes
    check(planner.solve(changed, rewards, tolerance=1e-8, initial_q=solved, changed_rows=rows[:0],
                        changed_from=unrelated), changed, solved)
    solved = planner.solve(changed, rewards, tolerance=1e-8, initial_q=solved, changed_from=changed)
    got = planner.solve(changed, rewards, gamma=0.9, tolerance=1e-8, initial_q=solved, changed_from=changed)
    check(got, changed, solved, gamma=0.9)
    with pytest.raises(RuntimeError, match="did not converge"):
        planner.solve(changed, rewards, gamma=0.9, tolerance=0.0, max_iterations=2, initial_q=got,
                      changed_from=changed)
    check(planner.solve(changed, rewards, gamma=0.9, tolerance=1e-8, initial_q=got, changed_from=changed),
          changed, got, gamma=0.9)
    again, _ = _changed_model(rng, changed, 1)
    with pytest.raises(ValueError, match="changed_rows must be rows of the model"):
        planner.solve(again, rewards, gamma=0.9, tolerance=1e-8, initial_q=got, changed_rows=[rewards.size],
                      changed_from=changed)
    with pytest.raises(ValueError, match="solves models of"):
        planner.solve(changed, rewards[:-1], tolerance=1e-8)


def test_resumed_value_iteration_given_back_its_own_q_changed_in_place_starts_afresh():
    """The planner reads the Q it returned, given back as the warm start, without a copy.  It hands it out
    read-only; an owner who made it writeable again may have changed it in place since, and then the solve is
    that of full sweeps from the changed values."""
    from rldt_course.planning import ResumedValueIteration

    matrix, rewards, fixed, initial = masked_problem(3)
    n_states, n_actions = rewards.shape
    no_mask = np.zeros_like(fixed)
    planner = ResumedValueIteration(n_states, n_actions)
    q = planner.solve(matrix, rewards, tolerance=1e-8, initial_q=initial, changed_from=None)
    kept = q.copy()
    assert not q.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        q[0, 0] = 1.0
    again = planner.solve(matrix, rewards, tolerance=1e-8, initial_q=q, changed_rows=[], changed_from=matrix)
    assert again is not q and np.array_equal(q, kept)  # a new array; the one given back is left as it was
    for row in (0, 1):  # made writeable, changed in place, then given back: full sweeps from what it holds now
        again.flags.writeable = True
        again[row, row] += 1.0
        expected, sweeps = reference_sweeps(matrix, rewards, 0.99, 1e-8, again, no_mask, 0.0)
        solved = planner.solve(matrix, rewards, tolerance=1e-8, initial_q=again, changed_rows=[], changed_from=matrix)
        np.testing.assert_array_equal(solved.reshape(-1), expected)
        assert planner.sweeps_ == sweeps
        again = solved


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_resumed_value_iteration_copied_reads_its_copy_of_the_q_it_returned(how):
    """A copied planner resumes from the copy of the Q it returned, as the original does from its own; that copy
    is writeable, and changed in place it is read as it is (full sweeps from what it holds), not as returned."""
    import copy
    import pickle

    from rldt_course.planning import ResumedValueIteration

    matrix, rewards, fixed, initial = masked_problem(5)
    n_states, n_actions = rewards.shape
    no_mask = np.zeros_like(fixed)
    planner = ResumedValueIteration(n_states, n_actions)
    q = planner.solve(matrix, rewards, tolerance=1e-8, initial_q=initial, changed_from=None)
    changed, rows = _changed_model(np.random.default_rng(5), matrix, 2)
    busiest = np.bincount(matrix.indices).argmax()
    for change in (0.0, 1.0):
        twin, twin_q = copy.deepcopy((planner, q)) if how == "deepcopy" else pickle.loads(pickle.dumps((planner, q)))
        assert twin_q is twin.returned and twin_q.flags.writeable
        twin_q[busiest] += change  # (changed in place, or not: the value of the state most rows lead to)
        expected, sweeps = reference_sweeps(changed, rewards, 0.99, 1e-8, twin_q, no_mask, 0.0)
        got = twin.solve(changed, rewards, tolerance=1e-8, initial_q=twin_q, changed_rows=rows,
                         changed_from=twin._transitions)
        np.testing.assert_array_equal(got.reshape(-1), expected)
        assert twin.sweeps_ == sweeps and not got.flags.writeable


def test_resumed_value_iteration_reads_rewards_changed_in_place_given_again():
    """Rewards given again by a caller that keeps no account of changes (no changed_from) may have been changed
    in place: float64 ones are read through a view the planner keeps, others converted afresh; exact both ways."""
    from rldt_course.planning import ResumedValueIteration

    matrix, rewards, fixed, initial = masked_problem(4)
    n_states, n_actions = rewards.shape
    no_mask = np.zeros_like(fixed)
    for given in (rewards.copy(), rewards.astype(np.float32)):
        planner = ResumedValueIteration(n_states, n_actions)
        q = planner.solve(matrix, given, tolerance=1e-8, initial_q=initial)
        for row in range(3):
            given[row, row % n_actions] += 2.0  # the same array, changed
            expected, sweeps = reference_sweeps(matrix, given.astype(np.float64), 0.99, 1e-8, q, no_mask, 0.0)
            q = planner.solve(matrix, given, tolerance=1e-8, initial_q=q)
            np.testing.assert_array_equal(q.reshape(-1), expected)
            assert planner.sweeps_ == sweeps


def test_reward_search_keeps_no_trace_between_searches_and_answers_as_reaches_reward():
    """CHECK-POLICY's search with its scratch space kept: each answer and, after a False one, the states
    reached are those of a fresh search (reaches_reward, reachable_states), in any order of questions."""
    from rldt_course.planning import RewardSearch, reachable_states, reaches_reward

    rng = np.random.default_rng(9)
    for _ in range(20):
        n_states, n_actions = int(rng.integers(2, 15)), int(rng.integers(1, 4))
        matrix = sparse.csr_matrix((rng.random((n_states * n_actions, n_states)) < 0.12) * 1.0)
        rewards = rng.normal(size=(n_states, n_actions))
        search = RewardSearch(n_states)
        for _ in range(3 * n_states):
            state, threshold = int(rng.integers(n_states)), float(rng.normal(scale=1.5))
            expected = reaches_reward(matrix, rewards, state, threshold, np.zeros(n_states, dtype=bool))
            assert search.reaches(matrix, rewards, state, threshold) == expected
            if not expected:
                np.testing.assert_array_equal(search.reached(), reachable_states(matrix, state, n_actions))
            assert not search._seen.any()  # nothing left marked for the next search


def test_resumed_value_iteration_keeps_its_index_of_predecessors_through_many_changes():
    """The rows a change adds to the index of predecessors fill its list of additions, which is then
    indexed afresh (more entries than the model had at first: room made for them); exact throughout."""
    from rldt_course.planning import ResumedValueIteration

    rng = np.random.default_rng(5)
    n_states, n_actions = 30, 2
    transitions, rewards = random_mdp(rng, n_states, n_actions, 0.05)
    matrix = sparse.csr_matrix(transitions.reshape(-1, n_states) * (rng.random((60, 30)) < 0.1))
    planner = ResumedValueIteration(n_states, n_actions)
    q = np.zeros((n_states, n_actions))
    previous, rows, room = None, None, None
    no_mask = np.zeros((n_states, n_actions), dtype=bool)
    for step in range(60):
        expected, sweeps = reference_sweeps(matrix, rewards, 0.99, 1e-9, q, no_mask, 0.0)
        q = planner.solve(matrix, rewards, tolerance=1e-9, initial_q=q, changed_rows=rows, changed_from=previous)
        np.testing.assert_array_equal(q.reshape(-1), expected)
        assert planner.sweeps_ == sweeps
        room = planner._predecessors.size if room is None else room
        previous = matrix
        dense = matrix.toarray()
        rows = np.unique(rng.integers(60, size=6))
        dense[rows] = (rng.random((len(rows), n_states)) < 0.3) * rng.random((len(rows), n_states))
        dense[rows] *= 0.95 / np.maximum(dense[rows].sum(axis=1, keepdims=True), 1e-12)
        matrix = sparse.csr_matrix(dense)
    assert planner._predecessors.size > room  # the model outgrew the room first made for its index
