"""R-MAX's tabular model and RL-DT's tree model (relative effects, eq. 3)."""

import numpy as np
import pytest

from rldt_course.envs.gridworld import LEFT, RIGHT, UP, GridWorldEnv
from rldt_course.models import TabularModel, TreeModel, with_optimism
from rldt_course.planning import value_iteration
from rldt_course.spaces import StateSpace


def test_tabular_model_counts_and_known_threshold():
    model = TabularModel(StateSpace((3,)), 2, known_threshold=2)
    assert not model.add(0, 1, 1.0, 2, False)
    assert model.add(0, 1, 3.0, 1, False)  # second visit: known now
    model.add(0, 1, 2.0, 1, True)
    arrays = model.to_arrays()
    assert model.known()[0, 1] and not model.known()[0, 0]
    assert arrays.rewards[0, 1] == pytest.approx(2.0)
    assert arrays.terminals[0, 1] == pytest.approx(1 / 3)
    row = arrays.transitions[0 * 2 + 1].toarray().ravel()
    np.testing.assert_allclose(row, [0, 1 / 3, 1 / 3])  # plus 1/3 ending: the row sums to 2/3
    assert model.next_state_counts(0, 1) == {2: 1, 1: 1}


def _tabular_from_scratch(visits, reward_sums, terminal_counts, entries, n_actions):
    """The tabular model's arrays built the direct way: scipy sums the (row, next state) counts."""
    import scipy.sparse as sparse

    n_states = visits.shape[0]
    divisor = np.maximum(visits, 1)
    rows = np.array([row for row, _ in entries], dtype=np.int64)
    columns = np.array([column for _, column in entries], dtype=np.int64)
    counts = np.array(list(entries.values()), dtype=np.float64)
    transitions = sparse.csr_matrix((counts / divisor.reshape(-1)[rows], (rows, columns)),
                                    shape=(n_states * n_actions, n_states))
    return transitions, reward_sums / divisor, terminal_counts / divisor


@pytest.mark.parametrize("seed", range(5))
def test_tabular_model_kept_layout_is_bit_identical_to_a_build_from_scratch(seed):
    # The CSR layout is kept between plans and laid out again only when a new (s, a, s') arrives;
    # after every experience its arrays must equal, bit for bit and in scipy's order, the ones
    # built from all the counts at once.
    rng = np.random.default_rng(seed)
    n_states, n_actions = int(rng.integers(2, 40)), int(rng.integers(1, 5))
    model = TabularModel(StateSpace((n_states,)), n_actions, known_threshold=int(rng.integers(1, 4)))
    visits = np.zeros((n_states, n_actions), dtype=np.int64)
    reward_sums = np.zeros((n_states, n_actions))
    terminal_counts = np.zeros((n_states, n_actions), dtype=np.int64)
    entries: dict[tuple[int, int], int] = {}
    for step in range(400):
        s, a = int(rng.integers(n_states)), int(rng.integers(n_actions))
        # A few successors per state-action, so counts repeat and new pairs keep arriving.
        s_next, r, done = int((s + rng.integers(-2, 3)) % n_states), float(rng.normal()), bool(rng.random() < 0.2)
        model.add(s, a, r, s_next, done)
        visits[s, a] += 1
        reward_sums[s, a] += r
        if done:
            terminal_counts[s, a] += 1
        else:
            entries[(s * n_actions + a, s_next)] = entries.get((s * n_actions + a, s_next), 0) + 1
        if step % 7 and step != 399:
            continue
        arrays = model.to_arrays()
        transitions, rewards, terminals = _tabular_from_scratch(visits, reward_sums, terminal_counts, entries,
                                                                n_actions)
        for name in ("indptr", "indices", "data"):
            got, expected = getattr(arrays.transitions, name), getattr(transitions, name)
            assert got.dtype == expected.dtype, name
            np.testing.assert_array_equal(got, expected, err_msg=name)
        assert arrays.transitions.shape == transitions.shape
        np.testing.assert_array_equal(arrays.rewards, rewards)
        np.testing.assert_array_equal(arrays.terminals, terminals)
        assert model.next_state_counts(s, a) == {c: k for (row, c), k in entries.items() if row == s * n_actions + a}


def test_with_optimism_values_unknown_state_actions_at_rmax_forever():
    model = TabularModel(StateSpace((2,)), 2)
    model.add(0, 0, -1.0, 1, False)
    arrays = with_optimism(model.to_arrays(), ~model.known(), 10.0 / (1 - 0.99))
    q, _ = value_iteration(arrays.transitions, arrays.rewards, arrays.terminals)
    assert q[0, 1] == pytest.approx(1000.0)
    assert q[0, 0] == pytest.approx(-1.0 + 0.99 * 1000.0)


def gridworld_experience(env, cells=None):
    """Every (state, action) of the gridworld once, as (features, action, reward, next features, terminated)."""
    for x in range(env.width):
        for y in range(env.height):
            if (x, y) == env.goal or (cells is not None and (x, y) not in cells):
                continue
            for action in range(4):
                nx, ny = env.transition(x, y, action)
                terminated = (nx, ny) == env.goal
                yield (x, y), action, env.goal_reward if terminated else env.step_reward, (nx, ny), terminated


def test_tree_model_learns_the_gridworld_exactly():
    env = GridWorldEnv()
    space = StateSpace((5, 5))
    model = TreeModel(space, 4)
    for experience in gridworld_experience(env):
        model.add(*experience)
    for (x, y), action, reward, (nx, ny), terminated in gridworld_experience(env):
        distribution, predicted_reward, predicted_end = model.predict((x, y), action)
        assert distribution == {(nx, ny): 1.0}
        assert predicted_reward == reward and predicted_end == float(terminated)


def test_tree_model_predicts_states_it_never_visited():
    # Experience only in the left half; the relative effect of UP (y + 1) carries over to the right half.
    env = GridWorldEnv()
    model = TreeModel(StateSpace((5, 5)), 4)
    for experience in gridworld_experience(env, cells={(x, y) for x in range(2) for y in range(4)}):
        model.add(*experience)
    distribution, _, _ = model.predict((3, 1), UP)
    assert distribution == {(3, 2): 1.0}


def test_predicted_next_states_stay_inside_the_space():
    model = TreeModel(StateSpace((5, 5)), 4)
    model.add((2, 2), RIGHT, -1.0, (3, 2), False)
    distribution, _, _ = model.predict((4, 2), RIGHT)  # +1 in x would leave the grid
    assert distribution == {(4, 2): 1.0}
    arrays = model.to_arrays()
    assert arrays.transitions.shape == (25 * 4, 25)


def test_eq3_multiplies_the_feature_predictions():
    space = StateSpace((4, 4))
    model = TreeModel(space, 1)
    # x changes by +1 half the time, y by +1 a quarter of the time, independently.
    for dx, dy in [(1, 1), (1, 0), (0, 0), (0, 0), (1, 0), (0, 0), (0, 1), (1, 0)]:
        model.add((1, 1), 0, 0.0, (1 + dx, 1 + dy), False)
    distribution, _, _ = model.predict((1, 1), 0)
    assert distribution[(2, 2)] == pytest.approx(0.5 * 0.25)
    assert distribution[(1, 1)] == pytest.approx(0.5 * 0.75)
    assert sum(distribution.values()) == pytest.approx(1.0)
    row = model.to_arrays().transitions[space.index((1, 1))].toarray().ravel()
    assert row[space.index((2, 2))] == pytest.approx(0.125)
    assert row.sum() == pytest.approx(1.0)


def test_to_arrays_agrees_with_predict_everywhere():
    env = GridWorldEnv()
    space = StateSpace((5, 5))
    model = TreeModel(space, 4)
    rng = np.random.default_rng(1)
    experiences = list(gridworld_experience(env))
    for i in rng.permutation(len(experiences))[:40]:
        model.add(*experiences[i])
    arrays = model.to_arrays()
    for state_index in range(space.n_states):
        state = space.unindex(state_index)
        for action in range(4):
            distribution, reward, end = model.predict(state, action)
            row = arrays.transitions[state_index * 4 + action].toarray().ravel()
            expected = np.zeros(space.n_states)
            for next_state, probability in distribution.items():
                expected[space.index(next_state)] += probability * (1 - end)
            np.testing.assert_allclose(row, expected, atol=1e-12)
            assert arrays.rewards[state_index, action] == pytest.approx(reward)
            assert arrays.terminals[state_index, action] == pytest.approx(end)


def test_empty_tree_model_predicts_no_change_and_no_reward():
    model = TreeModel(StateSpace((3, 3)), 2)
    assert model.predict((1, 1), LEFT) == ({(1, 1): 1.0}, 0.0, 0.0)
    arrays = model.to_arrays()
    assert arrays.transitions.sum() == pytest.approx(9 * 2)


def test_incremental_arrays_are_bit_identical_to_a_full_rebuild():
    """to_arrays rebuilds only the rows whose predictions changed: the result must equal a rebuild of every row."""
    import gymnasium as gym

    import rldt_course  # noqa: F401
    from rldt_course.agents import RLDT
    from rldt_course.experiments import run_episode

    env = gym.make("rldt_course/PenaltyKickTable-v0", ball_offset_mm=None)
    agent = RLDT(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward, seed=4)
    seen = set()
    for episode in range(40):
        run_episode(env, agent, seed=episode)
        model = agent.model_
        incremental = model.to_arrays()
        fresh = TreeModel(model.state_space, model.n_actions)
        fresh.feature_trees_, fresh.reward_tree_ = model.feature_trees_, model.reward_tree_
        fresh.termination_tree_ = model.termination_tree_
        full = fresh.to_arrays()
        for name in ("indptr", "indices", "data"):
            np.testing.assert_array_equal(getattr(incremental.transitions, name), getattr(full.transitions, name))
        # The compiled eq. 3 and the numpy + scipy one agree bit for bit on every row.
        rows = np.arange(len(fresh._all_inputs))
        counts, indptr, columns, values = fresh._eq3_rows_sparse(rows)
        np.testing.assert_array_equal(fresh._n_entries, counts)
        present = np.arange(fresh._columns.shape[1])[None, :] < counts[:, None]
        np.testing.assert_array_equal(fresh._columns[present], columns)
        np.testing.assert_array_equal(fresh._probabilities[present], values)
        np.testing.assert_array_equal(incremental.rewards, full.rewards)
        np.testing.assert_array_equal(incremental.terminals, full.terminals)
        seen.add(hash(incremental.transitions.data.tobytes() + incremental.rewards.tobytes()))
    assert len(seen) > 5  # the model did change along the way
    assert model.to_arrays() is model.to_arrays()  # nothing changed: the same arrays, no rebuild


def _csr_from_scratch(columns, probabilities, n_entries, terminals, n_states):
    """The continuing transitions of padded eq. 3 rows built row by row in numpy: the reference for _updated_csr."""
    indptr, indices, data = [0], [], []
    for row in range(len(n_entries)):
        values = probabilities[row, : n_entries[row]] * (1.0 - terminals[row])
        keep = values != 0.0
        indices.extend(columns[row, : n_entries[row]][keep])
        data.extend(values[keep])
        indptr.append(len(indices))
    return np.array(indptr), np.array(indices, dtype=np.int64), np.array(data)


@pytest.mark.parametrize("seed", range(6))
def test_updated_csr_equals_a_build_from_scratch_on_random_changes(seed):
    """The incremental CSR of TreeModel: changed rows made again, the rest kept, the old arrays never touched."""
    from rldt_course.models import _updated_csr

    rng = np.random.default_rng(seed)
    n_rows, n_states, width = 60, 9, 4

    def random_rows(rows):
        for row in rows:
            n = rng.integers(0, width + 1)
            columns[row] = 0
            probabilities[row] = 0.0
            columns[row, :n] = np.sort(rng.choice(n_states, n, replace=False))
            # Some entries are exact zeros, some vanish only once scaled by 1 - P(end).
            probabilities[row, :n] = rng.choice([0.0, 1e-320, 0.25, 0.5, 1.0], n)
            n_entries[row] = n
            terminals[row] = rng.choice([0.0, 0.5, 1.0])

    columns = np.zeros((n_rows, width), dtype=np.int64)
    probabilities = np.zeros((n_rows, width))
    n_entries = np.zeros(n_rows, dtype=np.int64)
    terminals = np.zeros(n_rows)
    random_rows(range(n_rows))
    csr = (np.zeros(n_rows + 1, dtype=np.int32), np.zeros(0, dtype=np.int32), np.zeros(0))
    csr = _updated_csr(*csr, np.arange(n_rows), columns, probabilities, n_entries, terminals)
    kinds = set()
    for _ in range(40):
        rows = np.sort(rng.choice(n_rows, rng.integers(1, 6), replace=False))
        kind = rng.integers(3)
        if kind == 0:  # new rows altogether
            random_rows(rows)
        elif kind == 1:  # the same next states, other probabilities
            probabilities[rows] *= rng.choice([0.5, 1.0], (len(rows), 1))
        else:  # nothing changed at all
            pass
        before = tuple(array.copy() for array in csr)
        new = _updated_csr(*csr, rows, columns, probabilities, n_entries, terminals)
        for old_array, copy in zip(csr, before):
            np.testing.assert_array_equal(old_array, copy)  # handed out before: never modified
        expected = _csr_from_scratch(columns, probabilities, n_entries, terminals, n_states)
        for got, want in zip(new, expected):
            np.testing.assert_array_equal(got, want)
        assert new[0].dtype == np.int32 and new[1].dtype == np.int32
        assert new[2] is not csr[2]
        kinds.add("kept layout" if new[0] is csr[0] else "new layout")
        csr = new
    assert kinds == {"kept layout", "new layout"}  # both ways were taken


def test_csr_matrix_without_checks_is_what_scipy_builds():
    import scipy.sparse as sparse

    from rldt_course.models import _csr_matrix

    rng = np.random.default_rng(0)
    dense = rng.random((7, 5)) * (rng.random((7, 5)) < 0.4)
    reference = sparse.csr_matrix(dense)
    indptr, indices, data = reference.indptr.copy(), reference.indices.copy(), reference.data.copy()
    for call in range(2):  # the first call learns scipy's layout, later ones copy it
        matrix = _csr_matrix(data, indices, indptr, dense.shape)
        assert type(matrix) is sparse.csr_matrix and matrix.shape == dense.shape
        assert set(matrix.__dict__) == set(reference.__dict__)
        if call:  # (the arrays taken as they are, not copied)
            assert matrix.data is data and matrix.indices is indices and matrix.indptr is indptr
        np.testing.assert_array_equal(matrix.toarray(), dense)
        np.testing.assert_array_equal(matrix @ np.arange(5.0), dense @ np.arange(5.0))
        assert matrix.has_canonical_format


def test_tree_model_rows_wider_than_the_compiled_pass_and_than_its_storage():
    """Rows of more than 16 combinations (numpy + scipy) and rows wider than the padded rows (widened) stay exact."""
    space = StateSpace((7, 7))
    model = TreeModel(space, 1)
    rng = np.random.default_rng(3)
    full_checks = 0
    for step in range(60):
        # Mostly one state-action, with many outcomes in both features: up to 5 x 5 = 25 combinations.
        state = (3, 3) if rng.random() < 0.7 else (int(rng.integers(7)), int(rng.integers(7)))
        next_state = tuple(int(np.clip(v + rng.integers(-2, 3), 0, 6)) for v in state)
        model.add(state, 0, float(rng.integers(3)), next_state, bool(rng.random() < 0.1))
        arrays = model.to_arrays()
        if step % 6 == 5:
            fresh = TreeModel(space, 1)
            fresh.feature_trees_, fresh.reward_tree_ = model.feature_trees_, model.reward_tree_
            fresh.termination_tree_ = model.termination_tree_
            full = fresh.to_arrays()
            for name in ("indptr", "indices", "data"):
                np.testing.assert_array_equal(getattr(arrays.transitions, name), getattr(full.transitions, name))
            np.testing.assert_array_equal(arrays.rewards, full.rewards)
            np.testing.assert_array_equal(arrays.terminals, full.terminals)
            full_checks += 1
    assert np.diff(arrays.transitions.indptr).max() > 16  # the numpy + scipy path was taken
    assert full_checks == 10


def test_arrays_handed_out_stay_as_they_were_while_the_model_learns():
    env = GridWorldEnv()
    model = TreeModel(StateSpace((5, 5)), 4)
    experiences = list(gridworld_experience(env))
    kept = []
    for i, experience in enumerate(experiences):
        model.add(*experience)
        if i % 10 == 0:
            arrays = model.to_arrays()
            copies = [a.copy() for a in (arrays.transitions.indptr, arrays.transitions.indices,
                                          arrays.transitions.data, arrays.rewards, arrays.terminals)]
            kept.append((arrays, copies))
    assert len({id(arrays) for arrays, _ in kept}) > 3
    for arrays, copies in kept:
        for array, copy in zip((arrays.transitions.indptr, arrays.transitions.indices, arrays.transitions.data,
                                arrays.rewards, arrays.terminals), copies):
            np.testing.assert_array_equal(array, copy)


def test_to_arrays_says_which_rows_of_the_transitions_changed():
    """Rows outside ``changed_rows`` are those of ``changed_from`` (the arrays before), entry for entry:
    what lets the planner resume from its last solve."""
    env = GridWorldEnv()
    model = TreeModel(StateSpace((5, 5)), 4)
    previous = model.to_arrays()
    assert previous.changed_from is None  # the first arrays: no account of changes
    n_changed = []
    for experience in gridworld_experience(env):
        model.add(*experience)
        arrays = model.to_arrays()
        if arrays is previous:
            continue
        assert arrays.changed_from is previous.transitions
        old, new = previous.transitions, arrays.transitions
        unchanged = np.setdiff1d(np.arange(new.shape[0]), arrays.changed_rows)
        for row in unchanged:
            np.testing.assert_array_equal(old.indices[old.indptr[row]:old.indptr[row + 1]],
                                          new.indices[new.indptr[row]:new.indptr[row + 1]])
            np.testing.assert_array_equal(old.data[old.indptr[row]:old.indptr[row + 1]],
                                          new.data[new.indptr[row]:new.indptr[row + 1]])
        if new is old:
            assert arrays.changed_rows.size == 0
        n_changed.append(arrays.changed_rows.size)
        previous = arrays
    assert 0 < np.median(n_changed) < 100  # usually a few of the 100 rows


def _noisy_experience(rng: np.random.Generator):
    """One experience of a small noisy MDP on 6 x 5 states: moves that sometimes slip, a goal that ends it."""
    state = (int(rng.integers(6)), int(rng.integers(5)))
    action = int(rng.integers(3))
    x1, x2 = state
    if action == 0 and rng.random() < 0.8:
        x1 = min(x1 + 1, 5)
    elif action == 1:
        x2 = max(x2 - int(rng.integers(1, 3)), 0)
    goal = action == 2 and x1 == 5
    terminated = bool(goal and rng.random() < 0.7)
    reward = 10.0 if goal else (-1.0 if rng.random() < 0.9 else -2.0)
    return state, action, reward, (x1, x2), terminated


def _built_afresh(model: TreeModel) -> TreeModel:
    """A model on deep copies of ``model``'s trees that has never been asked for its arrays (builds them from scratch)."""
    import copy

    fresh = TreeModel(model.state_space, model.n_actions)
    fresh.feature_trees_ = copy.deepcopy(model.feature_trees_)
    fresh.reward_tree_ = copy.deepcopy(model.reward_tree_)
    fresh.termination_tree_ = copy.deepcopy(model.termination_tree_)
    return fresh


@pytest.mark.parametrize("seed", range(2))
def test_to_arrays_at_every_step_is_a_build_from_scratch(seed):
    """After every experience the kept model equals one built afresh on copies of its trees, bit for bit;
    ``changed_rows`` are exactly the rows whose eq. 3 or termination changed (every row after a new
    outcome), and what did not change is the same array as before."""
    space, n_actions = StateSpace((6, 5)), 3
    rng = np.random.default_rng(seed)
    model = TreeModel(space, n_actions)
    previous = previous_fresh = None
    kept_rows = 0
    for _ in range(300):
        model.add(*_noisy_experience(rng))
        arrays = model.to_arrays()
        fresh = _built_afresh(model)
        full = fresh.to_arrays()
        for name in ("indptr", "indices", "data"):
            np.testing.assert_array_equal(getattr(arrays.transitions, name), getattr(full.transitions, name))
        np.testing.assert_array_equal(arrays.rewards, full.rewards)
        np.testing.assert_array_equal(arrays.terminals, full.terminals)
        if previous is not None and arrays is not previous:
            assert arrays.changed_from is previous.transitions
            old = [previous_fresh._predictions[key] for key in fresh._feature_keys]
            new = [fresh._predictions[key] for key in fresh._feature_keys]
            if all(np.array_equal(o[0], n[0]) for o, n in zip(old, new)):
                differs = np.zeros(len(fresh._all_inputs), dtype=bool)
                for o, n in zip(old, new):
                    differs |= (o[1] != n[1]).any(axis=1)
                differs |= previous_fresh._predictions["terminal"] != fresh._predictions["terminal"]
                np.testing.assert_array_equal(arrays.changed_rows, np.flatnonzero(differs))
                kept_rows += 1
            else:  # a new outcome: every row made again
                np.testing.assert_array_equal(arrays.changed_rows, np.arange(len(fresh._all_inputs)))
            assert (arrays.rewards is previous.rewards) == np.array_equal(arrays.rewards, previous.rewards)
            assert (arrays.terminals is previous.terminals) == np.array_equal(arrays.terminals, previous.terminals)
        elif previous is not None:  # nothing changed: the same arrays
            np.testing.assert_array_equal(full.transitions.data, previous.transitions.data)
        previous, previous_fresh = arrays, fresh
    assert kept_rows > 100  # mostly rows made again, not the whole model


@pytest.mark.parametrize("seed", range(2))
def test_to_arrays_with_kept_or_new_next_states_is_a_build_from_scratch(seed):
    """The usual change (eq. 3 of a few rows, no new termination) whose rows keep their next states (the
    data written in place of a copy, ``_eq3_and_csr``) and the one where some row's next states change
    (the general CSR update, ``_updated_csr``) both give the arrays a build from scratch gives; the
    matrices handed out before are never modified."""
    space, n_actions = StateSpace((6, 5)), 3
    rng = np.random.default_rng(seed)
    model = TreeModel(space, n_actions)
    handed_out = []  # (matrix, copies of its arrays)
    kinds = set()
    previous = None
    for _ in range(300):
        model.add(*_noisy_experience(rng))
        arrays = model.to_arrays()
        if previous is not None and arrays is not previous and arrays.terminals is previous.terminals:
            new, old = arrays.transitions, previous.transitions
            kinds.add("same next states" if new.indices is old.indices else "other next states")
        handed_out.append((arrays.transitions, [a.copy() for a in (arrays.transitions.indptr,
                                                                   arrays.transitions.indices,
                                                                   arrays.transitions.data)]))
        previous = arrays
    full = _built_afresh(model).to_arrays()
    for name in ("indptr", "indices", "data"):
        np.testing.assert_array_equal(getattr(previous.transitions, name), getattr(full.transitions, name))
    for matrix, copies in handed_out:
        for array, kept in zip((matrix.indptr, matrix.indices, matrix.data), copies):
            np.testing.assert_array_equal(array, kept)
    assert kinds == {"same next states", "other next states"}  # both ways were taken


def test_to_arrays_of_a_student_tree_takes_the_general_path():
    """A tree that is not our C45Tree is compared, not asked for its routing: the arrays equal our trees'."""
    from rldt_course.trees import C45Tree

    class StudentTree:  # our tree's predictions through the methods a student's tree has, nothing more
        def __init__(self):
            self._tree = C45Tree()

        @property
        def n_experiences_(self):
            return self._tree.n_experiences_

        def add(self, x, y):
            return self._tree.add(x, y)

        def predict_many(self, X):
            return self._tree.predict_many(X)

        def predict_mean_many(self, X):
            return self._tree.predict_mean_many(X)

    space, n_actions = StateSpace((6, 5)), 3
    rng = np.random.default_rng(3)
    ours, theirs = TreeModel(space, n_actions), TreeModel(space, n_actions, tree_factory=StudentTree)
    for _ in range(150):
        experience = _noisy_experience(rng)
        ours.add(*experience)
        theirs.add(*experience)
        mine, student = ours.to_arrays(), theirs.to_arrays()
        for name in ("indptr", "indices", "data"):
            np.testing.assert_array_equal(getattr(mine.transitions, name), getattr(student.transitions, name))
        np.testing.assert_array_equal(mine.rewards, student.rewards)
        np.testing.assert_array_equal(mine.terminals, student.terminals)
