"""The memory an agent's step reads: the numpy arrays one agent holds after a trial of experiment 2.

RL-DT's step reads its trees' arrays (the count tables, the experiences, the flattened nodes), the
kept routing of every state-action and the planner's arrays, some megabytes: far more than a core's
caches hold.  Its compiled calls run about twice as slow inside a trial as when replayed alone, and
the same trial runs a third slower when the machine is busy with other work, while Q-learning's
(some forty kilobytes) does not (issue 12).  This counts the bytes of every array reachable from the
agent, each buffer once (a view is counted with its base), under the part of the agent that holds it.

Run with ``python -m benchmarks.bench_memory``.
"""

from __future__ import annotations

import argparse
from collections import deque
from typing import Any

import numpy as np

from benchmarks.bench_experiments import ENV_ID
from benchmarks.timing import report
from rldt_course.agents import RLDT, QLearning
from rldt_course.experiments import make_agent, run_trial

# Objects looked into for arrays: the course's own, scipy's sparse matrices, and the containers holding them.
_SEARCHED_MODULES = ("rldt_course", "scipy.sparse")


def array_bytes(root: Any, depth: int = 2) -> dict[str, int]:
    """Bytes of the numpy arrays reachable from ``root``, by the path of attribute names that reaches them.

    The search goes through the attributes of the course's objects (and of scipy's sparse matrices),
    breadth first, and through the lists, tuples, sets and dicts among them.  Each buffer is counted
    once, under the first ``depth`` attribute names of the shortest path to it (a view goes with its
    base; "" for arrays held by ``root`` through containers alone).
    """
    counted: set[int] = set()
    seen: set[int] = set()
    parts: dict[str, int] = {}
    queue = deque([(root, ())])
    while queue:
        item, path = queue.popleft()
        if id(item) in seen:
            continue
        seen.add(id(item))
        if isinstance(item, np.ndarray):
            base = item
            while isinstance(base.base, np.ndarray):
                base = base.base
            owner = base if base.base is None else base.base  # (an array over another object's memory)
            if id(owner) not in counted:
                counted.add(id(owner))
                key = ".".join(path[:depth])
                parts[key] = parts.get(key, 0) + base.nbytes
            continue
        if isinstance(item, dict):
            queue.extend((value, path) for value in item.values())
        elif isinstance(item, (list, tuple, set, frozenset)):
            queue.extend((value, path) for value in item)
        elif type(item).__module__.startswith(_SEARCHED_MODULES):
            attributes = dict(getattr(item, "__dict__", {}))
            for name in getattr(type(item), "__slots__", ()):
                if hasattr(item, name):
                    attributes[name] = getattr(item, name)
            queue.extend((value, (*path, name)) for name, value in attributes.items())
    return parts


def trained_agent(agent_class: type, n_episodes: int, trial: int = 0) -> Any:
    """The agent of ``run_trial(agent_class, ENV_ID, trial=trial, n_episodes=n_episodes)`` on experiment 2's
    random ball, as it is at the trial's end (the trial's own run, through a factory that keeps the agent)."""
    built = []

    def keep(env, seed):
        built.append(make_agent(agent_class, env, seed))
        return built[-1]

    run_trial(keep, ENV_ID, trial=trial, n_episodes=n_episodes, env_kwargs={"ball_offset_mm": None},
              algorithm=agent_class.name)
    return built[0]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_memory", description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1500, help="episodes of the trial (experiment 2: 1500)")
    parser.add_argument("--parts", type=int, default=8, help="how many of RL-DT's largest parts to list")
    parser.add_argument("--depth", type=int, default=2,
                        help="attribute names a part is named by (3: each tree's statistics and flattened tree)")
    args = parser.parse_args(argv)
    for agent_class in (RLDT, QLearning):
        parts = array_bytes(trained_agent(agent_class, args.episodes), depth=args.depth)
        total = sum(parts.values())
        report(f"{agent_class.name}: arrays held after experiment 2's trial 0", total / 1e6, "MB")
        if agent_class is RLDT:
            for name, size in sorted(parts.items(), key=lambda part: -part[1])[:args.parts]:
                report(f"  {name or '(its own)'}", size / 1e3, "KB")


if __name__ == "__main__":
    main()
