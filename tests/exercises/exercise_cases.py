"""Generated cases shared by the graded tests: random MDPs, experiences and models (hypothesis strategies)."""

from __future__ import annotations

import numpy as np
from hypothesis import Phase, settings, strategies as st


def graded(max_examples: int):
    """Hypothesis settings of a graded test.

    The examples are derived from the test itself (``derandomize``), so a student's grade does not
    change from run to run; there is no shrinking, so a missing answer fails at once instead of
    being replayed hundreds of times; and no example database is written into the student's folder.
    """
    return settings(max_examples=max_examples, deadline=None, derandomize=True, database=None,
                    phases=(Phase.explicit, Phase.generate))


def random_mdp(seed: int, n_states: int, n_actions: int, terminal_mass: float = 0.3, sparsity: float = 0.5):
    """A random MDP as dense arrays: P (S, A, S) with rows summing to at most 1, and R (S, A)."""
    rng = np.random.default_rng(seed)
    transitions = rng.random((n_states, n_actions, n_states)) * (rng.random((n_states, n_actions, n_states)) < sparsity)
    transitions += 1e-3
    transitions /= transitions.sum(axis=2, keepdims=True)
    transitions *= 1.0 - terminal_mass * rng.random((n_states, n_actions, 1))
    rewards = rng.normal(size=(n_states, n_actions)).round(2)
    return transitions, rewards


@st.composite
def mdps(draw, max_states: int = 7, max_actions: int = 4):
    """(transitions, rewards, gamma) of a random MDP."""
    seed = draw(st.integers(0, 2**31 - 1))
    n_states = draw(st.integers(1, max_states))
    n_actions = draw(st.integers(1, max_actions))
    terminal_mass = draw(st.sampled_from([0.0, 0.3, 1.0]))
    gamma = draw(st.sampled_from([0.0, 0.5, 0.9, 0.95]))
    transitions, rewards = random_mdp(seed, n_states, n_actions, terminal_mass)
    return transitions, rewards, gamma


@st.composite
def labelled_inputs(draw, max_rows: int = 25, max_features: int = 3, max_value: int = 4, max_outcomes: int = 3):
    """(X, Y): integer inputs <a, s1..sn> of shape (n, d) and hashable outcomes, like a model tree's data."""
    n_rows = draw(st.integers(1, max_rows))
    n_features = draw(st.integers(1, max_features))
    values = st.integers(0, max_value)
    X = np.array(draw(st.lists(st.lists(values, min_size=n_features, max_size=n_features),
                               min_size=n_rows, max_size=n_rows)), dtype=np.int64)
    kind = draw(st.sampled_from(["int", "bool", "float"]))
    if kind == "int":
        Y = draw(st.lists(st.integers(-1, max_outcomes - 2), min_size=n_rows, max_size=n_rows))
    elif kind == "bool":
        Y = draw(st.lists(st.booleans(), min_size=n_rows, max_size=n_rows))
    else:
        Y = draw(st.lists(st.sampled_from([-1.0, 0.5, 10.0]), min_size=n_rows, max_size=n_rows))
    # Often let the outcome depend on the inputs, so trees have real structure to find.
    if draw(st.booleans()) and kind == "int":
        feature = draw(st.integers(0, n_features - 1))
        threshold = draw(st.integers(0, max_value))
        Y = [int(x[feature] > threshold) - (1 if y < 0 else 0) for x, y in zip(X, Y)]
    return X, Y


def gridworld_experiences(n_steps: int = 300, seed: int = 0, env=None):
    """A seeded random walk in the Fig. 2 gridworld, as model-learning data.

    Returns
    -------
    X : numpy.ndarray of shape (n_steps, 3)
        Inputs <a, x, y>.
    targets : dict
        ``"x"`` and ``"y"``: the relative changes; ``"reward"``; ``"terminated"``;
        ``"experiences"``: the (state, action, reward, next_state, terminated) tuples.
    """
    from rldt_course.envs.gridworld import GridWorldEnv

    env = env if env is not None else GridWorldEnv()
    rng = np.random.default_rng(seed)
    position = env.start
    rows, experiences = [], []
    for _ in range(n_steps):
        action = int(rng.integers(4))
        next_position = env.transition(*position, action)
        terminated = next_position == env.goal
        reward = env.goal_reward if terminated else env.step_reward
        rows.append((action, *position))
        experiences.append((tuple(position), action, reward, tuple(next_position), terminated))
        position = env.start if terminated else next_position
    X = np.array(rows, dtype=np.int64)
    targets = {
        "x": [e[3][0] - e[0][0] for e in experiences],
        "y": [e[3][1] - e[0][1] for e in experiences],
        "reward": [e[2] for e in experiences],
        "terminated": [e[4] for e in experiences],
        "experiences": experiences,
    }
    return X, targets


class ReferenceSplit:
    """The reference tree's choice at a node, with the attributes a student's tree reads."""

    def __init__(self, split):
        self.feature, self.kind, self.value, self.gain = split.feature, split.kind, split.value, split.gain

    def passes(self, x) -> bool:
        return bool(x[self.feature] > self.value) if self.kind == "numeric" else bool(x[self.feature] == self.value)


def reference_splitter(X, Y):
    """C4.5's best test on (X, Y) as rldt_course.trees.C45Tree chooses it (its root), or None."""
    from rldt_course.trees import C45Tree, Split

    root = C45Tree.from_data(np.asarray(X), list(Y)).root_
    return ReferenceSplit(root) if isinstance(root, Split) else None


def small_kick_table(goal_rates=None):
    """A kick table of one ball offset (30 mm) whose best kick is 4 MOVE-OUTs from the start.

    The agents learn on it through ``PenaltyKickTable-v0`` (``env_kwargs={"table": ...}``) without
    the physics calibration: every kick from leg position j scores ``goal_rates[j]`` of the time,
    and moving to the first or the last position tips the robot over (past them is a fall too).
    """
    from rldt_course.envs.kick_table import KickTable
    from rldt_course.envs.penalty_kick import n_leg_bins

    n_legs = n_leg_bins()
    start = 1  # as the physics robot's: one MOVE-IN from the inner end of the workspace
    if goal_rates is None:
        goal_rates = np.full(n_legs, 0.1)
        goal_rates[start + 3], goal_rates[start + 4] = 0.75, 0.85
    kicks = np.full((1, n_legs), 100, dtype=np.int64)
    goals = np.round(np.asarray(goal_rates)[None, :] * 100).astype(np.int64)
    move_falls = np.zeros((1, n_legs), dtype=np.int64)
    move_falls[0, 0] = move_falls[0, -1] = 100
    ball_bins = np.zeros((1, n_legs, 81), dtype=np.int64)
    ball_bins[0, :, 27] = 100
    return KickTable(
        offsets_mm=np.array([30.0]), foot_shifts_mm=148.0 + 4.0 * np.arange(n_legs), leg_bins=np.arange(n_legs),
        start_index=start, kicks=kicks, goals=goals, misses=kicks - goals, kick_falls=np.zeros_like(kicks),
        arrivals=np.full((1, n_legs), 100, dtype=np.int64), move_falls=move_falls, ball_bins=ball_bins,
    )
