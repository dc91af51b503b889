"""RL-DT's model rebuild, ``TreeModel.to_arrays``, on experiment 2's recorded experience stream.

``python -m benchmarks.bench_model`` feeds the stream (``benchmarks/data/experiment2_stream.npz``,
see ``benchmarks.experience_stream``) to a ``TreeModel`` of the penalty kick's state space, one
experience at a time.  After every experience that changed a tree's predictions (the paper's CH)
it asks for the model of every state-action, as RL-DT's next action would, and times that call
alone.  It prints the median over replays of the time per experience and of the median call.  The
model's planning and the environment, which run between those calls in a real trial, are left out.
The caches are warmer than in a trial, so the figures are lower than a trial's.  The last arrays
are checked against a model built from scratch on copies of the trees.
"""

from __future__ import annotations

import copy
import statistics
import time

import numpy as np

from benchmarks.timing import report
from rldt_course.models import TreeModel
from rldt_course.spaces import StateSpace

# The penalty kick's factored state: ball bins x leg bins, and its three actions (the stream's inputs).
STATE_NVEC = (81, 10)
N_ACTIONS = 3


def replay(stream: dict) -> tuple[list[float], TreeModel]:
    """Wall seconds of each ``to_arrays`` call while the stream is fed to a fresh model, and the model."""
    inputs, changes = stream["inputs"].astype(int).tolist(), stream["changes"].astype(int).tolist()
    rewards, terminated = stream["rewards"].tolist(), stream["terminated"].tolist()
    model = TreeModel(StateSpace(STATE_NVEC), N_ACTIONS)
    times = []
    for (action, *state), change, reward, end in zip(inputs, changes, rewards, terminated):
        next_state = tuple(s + c for s, c in zip(state, change))
        if model.add(tuple(state), action, reward, next_state, bool(end)) or not times:
            start = time.perf_counter()
            model.to_arrays()
            times.append(time.perf_counter() - start)
    return times, model


def bench_model(repeats: int = 3) -> float:
    """Median over ``repeats`` replays of the ``to_arrays`` time per experience (seconds)."""
    from benchmarks.experience_stream import load, stale_warning

    stream = load()
    if stale_warning(stream):
        print("warning:", stale_warning(stream))
    n = len(stream["rewards"])
    replay(stream)  # compile or load the kernels
    per_experience, median_call = [], []
    for _ in range(repeats):
        times, model = replay(stream)
        per_experience.append(sum(times) / n)
        median_call.append(statistics.median(times))
    # Exact: the kept arrays are those of a model built afresh on the same trees.
    kept = model.to_arrays()
    fresh = TreeModel(model.state_space, model.n_actions)
    fresh.feature_trees_ = copy.deepcopy(model.feature_trees_)
    fresh.reward_tree_, fresh.termination_tree_ = copy.deepcopy((model.reward_tree_, model.termination_tree_))
    full = fresh.to_arrays()
    for name in ("indptr", "indices", "data"):
        assert np.array_equal(getattr(kept.transitions, name), getattr(full.transitions, name)), "arrays differ"
    assert np.array_equal(kept.rewards, full.rewards) and np.array_equal(kept.terminals, full.terminals)
    print(f"-- {len(times)} calls of to_arrays over {n} experiences")
    report("TreeModel.to_arrays per experience, experiment 2's stream", statistics.median(per_experience) * 1e6, "us")
    report("TreeModel.to_arrays, median call", statistics.median(median_call) * 1e6, "us")
    return statistics.median(per_experience)


def main() -> None:
    bench_model()


if __name__ == "__main__":
    main()
