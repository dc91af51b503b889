"""The memory benchmark (issue 12): the bytes of the arrays an agent holds, each buffer once, by the part holding it."""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/ is not part of the package
from benchmarks import bench_memory  # noqa: E402
from rldt_course.agents import RLDT  # noqa: E402
from rldt_course.experiments import make_agent, run_episode  # noqa: E402
from rldt_course.planning import ResumedValueIteration  # noqa: E402


def _own_arrays(item) -> dict[str, int]:
    return {name: value.nbytes for name, value in vars(item).items() if isinstance(value, np.ndarray)}


def test_each_buffer_is_counted_once_under_the_attribute_that_holds_it():
    planner = ResumedValueIteration(7, 3)
    # Its sweep_arrays tuple holds the same arrays again: they are not counted twice.
    assert bench_memory.array_bytes(planner) == _own_arrays(planner)
    q = np.zeros((7, 3))
    expected = {**_own_arrays(planner), "returned": q.nbytes}
    planner.returned, planner.returned_rows = q, q.reshape(-1)[2:]  # a view goes with its base
    assert bench_memory.array_bytes(planner) == expected
    # Arrays held through containers alone, and a path named by its first names only.
    assert bench_memory.array_bytes([q, {"a": q[1:]}]) == {"": q.nbytes}
    assert bench_memory.array_bytes({"planner": planner}, depth=0) == {"": sum(expected.values())}


def test_an_rldt_agents_arrays_are_its_model_and_planner():
    env = gym.make("rldt_course/GridWorld-v0")
    agent = make_agent(RLDT, env, 0)
    for episode in range(3):
        run_episode(env, agent, seed=episode)
    parts = bench_memory.array_bytes(agent)
    assert parts["visits_"] == agent.visits_.nbytes and parts["q_"] == agent.q_.nbytes
    assert parts["_planner._kept"] == agent._planner._kept.nbytes
    tree = agent.model_.reward_tree_
    assert parts["model_.reward_tree_"] >= tree._statistics.tables.nbytes + tree._compiled.children.nbytes
