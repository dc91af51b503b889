"""The C4.5 tree's speed: one incremental ``add`` on a grown tree, and ``predict_many``.

Run with ``python -m benchmarks.bench_trees``.  Targets (issue 2's tree work): ``add`` median under
0.3 ms on a tree holding about 5,000 experiences with 3 inputs of about 40 values each and a
stochastic outcome; ``predict_many`` on 10,000 rows under 5 ms median.  Issue 12: RL-DT's four
trees fed experiment 2's recorded experience stream (``benchmarks/data/experiment2_stream.npz``,
see ``benchmarks.experience_stream``), add + predict at most 240 us per experience, exact
(``--stream`` runs only that); the same stream's adds alone, in one call for the four trees
(``tree_group.TreeGroup``), are what RL-DT's ``TreeModel.add`` costs.  ``--regrowth`` times only
the regrowths of subtrees within those adds (``C45Tree._regrow``: about 1,700 of them, the CPU
they take in all).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from benchmarks.timing import median_seconds, report
from rldt_course.trees import C45Tree


def revisited_experiences(n: int, seed: int = 0, n_values: int = 40, n_visited: int = 1000):
    """RL-DT-like experience: a kick-style reward tree on <a, s1, s2> (a in 0..2, s1 and s2 with
    40 values each), where an agent revisits about 1,000 state-actions with skewed frequencies
    and the reward of action 2 is stochastic (+20 with a probability that depends on s1 - s2,
    else -2), the other actions cost -1."""
    rng = np.random.default_rng(seed)
    visited = np.column_stack([rng.integers(0, 3, n_visited), rng.integers(0, n_values, (n_visited, 2))])
    frequency = 1.0 / np.sqrt(np.arange(1, n_visited + 1))
    X = visited[rng.choice(n_visited, size=n, p=frequency / frequency.sum())]
    p_goal = np.clip(1 - np.abs(X[:, 1] - X[:, 2]) / 10, 0.05, 0.95)
    Y = np.where(X[:, 0] == 2, np.where(rng.random(n) < p_goal, 20, -2), -1)
    return X, Y


def noisy_experiences(n: int, seed: int = 0, n_values: int = 40, noise: float = 0.2):
    """The worst case: inputs <a, s1, s2> with 40 values each drawn uniformly (almost every
    input is new), the outcome (-1, 0, +1) depends on the first input and with probability
    ``noise`` is replaced by a random one.  The unpruned tree fits the noise down to single
    experiences, its splits at nodes of hundreds of experiences are near ties, and about half
    of the adds change one of them, so that subtree must be regrown."""
    rng = np.random.default_rng(seed)
    X = rng.integers(0, n_values, size=(n, 3))
    Y = np.where(X[:, 0] < n_values // 2, 1, np.where(X[:, 0] >= 3 * n_values // 4, -1, 0))
    flip = rng.random(n) < noise
    Y[flip] = rng.integers(-1, 2, size=flip.sum())
    return X, Y


def time_adds(tree: C45Tree, X: np.ndarray, Y: np.ndarray) -> tuple[list[float], list[float]]:
    """Wall and CPU seconds of each ``tree.add`` (CPU time is steadier on a shared machine)."""
    wall, cpu = [], []
    for x, y in zip(X.tolist(), Y.tolist()):
        start, start_cpu = time.perf_counter(), time.process_time()
        tree.add(x, y)
        cpu.append(time.process_time() - start_cpu)
        wall.append(time.perf_counter() - start)
    return wall, cpu


def replay_stream(stream: dict, make_tree=C45Tree, predict: bool = True) -> tuple[float, list]:
    """CPU seconds to feed the stream to RL-DT's trees, each experience added and then predicted at its input.

    The trees are the model's: one per state feature (its relative change), the reward and the
    termination tree.  ``predict=False``: only the adds (what ``TreeModel.add`` costs).  Returns
    the seconds and the trees.
    """
    inputs, changes = stream["inputs"].tolist(), stream["changes"].tolist()
    rewards, terminated = stream["rewards"].tolist(), stream["terminated"].tolist()
    trees = [make_tree() for _ in range(len(changes[0]) + 2)]
    start = time.process_time()
    for x, change, reward, end in zip(inputs, changes, rewards, terminated):
        for tree, y in zip(trees, (*change, reward, end)):
            tree.add(x, y)
            if predict:
                tree.predict(x)
    return time.process_time() - start, trees


def bench_stream(repeats: int = 3) -> float:
    """Median over ``repeats`` replays of the CPU time per experience of ``replay_stream`` (seconds)."""
    from benchmarks.experience_stream import load, stale_warning

    stream = load()
    if stale_warning(stream):
        print("warning:", stale_warning(stream))
    n = len(stream["rewards"])
    seconds = []
    for _ in range(repeats):
        elapsed, trees = replay_stream(stream)
        seconds.append(elapsed / n)
    # Exact: each incrementally grown tree is the tree C4.5 grows from scratch on the whole stream.
    outcomes = [*stream["changes"].T.tolist(), stream["rewards"].tolist(), stream["terminated"].tolist()]
    for tree, Y in zip(trees, outcomes):
        assert tree.to_text() == C45Tree.from_data(stream["inputs"], Y).to_text(), "incremental tree differs"
    report(f"C4.5 add + predict, experiment 2's stream ({n} experiences, 4 trees)",
           statistics.median(seconds) * 1e6, "us", "<= 240 us per experience")
    adds = [replay_stream(stream, predict=False)[0] / n for _ in range(repeats)]
    report("C4.5 add alone, the same stream (4 trees)", statistics.median(adds) * 1e6, "us")
    grouped = [replay_group(stream) for _ in range(repeats)]
    for tree, alone in zip(grouped[-1][1], trees):
        assert tree.to_text() == alone.to_text(), "the trees added to together differ"
    report("the same adds in one call for the 4 trees (TreeGroup, as TreeModel.add)",
           statistics.median(elapsed for elapsed, _ in grouped) / n * 1e6, "us")
    return statistics.median(seconds)


def replay_group(stream: dict) -> tuple[float, list]:
    """CPU seconds to feed the stream to RL-DT's trees together (``tree_group.TreeGroup``), and the trees."""
    from rldt_course.tree_group import TreeGroup

    inputs, changes = stream["inputs"].tolist(), stream["changes"].tolist()
    rewards, terminated = stream["rewards"].tolist(), stream["terminated"].tolist()
    trees = [C45Tree() for _ in range(len(changes[0]) + 2)]
    group = TreeGroup(trees)
    start = time.process_time()
    for x, change, reward, end in zip(inputs, changes, rewards, terminated):
        group.add(x, (*change, reward, end))
    return time.process_time() - start, trees


class _TimedRegrowth(C45Tree):
    """A ``C45Tree`` that adds up the CPU time of its regrowths (``_regrow``) in ``seconds``, for all such trees."""

    seconds = 0.0
    count = 0

    def _regrow(self, node: int, parent: int, went_true: bool) -> None:
        start = time.process_time()
        super()._regrow(node, parent, went_true)
        _TimedRegrowth.seconds += time.process_time() - start
        _TimedRegrowth.count += 1


def bench_regrowth(repeats: int = 5) -> float:
    """Median over ``repeats`` replays of experiment 2's stream (adds alone) of the CPU its regrowths take (seconds)."""
    from benchmarks.experience_stream import load

    stream = load()
    replay_stream(stream, _TimedRegrowth, predict=False)  # compiled code loaded, caches warm
    seconds = []
    for _ in range(repeats):
        _TimedRegrowth.seconds, _TimedRegrowth.count = 0.0, 0
        replay_stream(stream, _TimedRegrowth, predict=False)
        seconds.append(_TimedRegrowth.seconds)
    report(f"C4.5 regrowths in the stream's adds ({_TimedRegrowth.count} of them), in all",
           statistics.median(seconds) * 1e3, "ms")
    return statistics.median(seconds)


def main() -> None:
    import sys

    if "--regrowth" in sys.argv[1:]:
        bench_regrowth()
        return
    bench_stream()
    if "--stream" in sys.argv[1:]:
        return
    n_grown, n_timed = 5_000, 1_000
    for name, make in (("revisited (RL-DT-like)", revisited_experiences), ("all-new noisy (worst case)", noisy_experiences)):
        X, Y = make(n_grown + n_timed)
        start = time.perf_counter()
        tree = C45Tree.from_data(X[:n_grown], Y[:n_grown])
        build = time.perf_counter() - start
        print(f"-- {name}: {tree.n_leaves_} leaves, depth {tree.depth_} after {n_grown} experiences")
        report("from_data, 5,000 experiences", build * 1e3, "ms")
        adds, adds_cpu = time_adds(tree, X[n_grown:], Y[n_grown:])
        report("add() median, 5,000-6,000 experiences", statistics.median(adds) * 1e3, "ms", "< 0.3 ms")
        report("add() median CPU time", statistics.median(adds_cpu) * 1e3, "ms")
        report("add() 90th percentile", float(np.percentile(adds, 90)) * 1e3, "ms")
        report("add() mean (includes regrowing changed subtrees)", statistics.mean(adds) * 1e3, "ms")

    # Predictions on the bigger (worst-case) tree.
    rows = np.random.default_rng(1).integers(0, 40, size=(10_000, 3))
    tree.predict_many(rows)  # flattening the tree for numpy happens once per change
    report("predict_many, 10,000 rows", median_seconds(lambda: tree.predict_many(rows)) * 1e3, "ms", "< 5 ms")
    report("predict_mean_many, 10,000 rows", median_seconds(lambda: tree.predict_mean_many(rows)) * 1e3, "ms")

    def flatten_and_predict() -> None:
        tree._with_every_outcome(tree._compiled, rebuild=True)  # laid out again, as after a big change
        tree.predict_many(rows)

    report("predict_many right after a change (flatten + route)", median_seconds(flatten_and_predict) * 1e3, "ms")

    # RL-DT's own scale: the gridworld-sized tree of a few hundred deterministic experiences.
    rng = np.random.default_rng(2)
    small_X = np.column_stack([rng.integers(0, 4, 600), rng.integers(0, 10, 600), rng.integers(0, 10, 600)])
    small_Y = np.where(small_X[:, 0] == 0, -1, np.where(small_X[:, 0] == 1, 1, 0))
    small_Y[(small_X[:, 0] == 0) & (small_X[:, 1] == 0)] = 0  # a wall on the left edge
    small = C45Tree.from_data(small_X[:400], small_Y[:400])
    small_adds, _ = time_adds(small, small_X[400:], small_Y[400:])
    report("add() median, gridworld-like tree of 400-600 experiences", statistics.median(small_adds) * 1e3, "ms")


if __name__ == "__main__":
    main()
