"""Record the golden outputs of seeded learning runs: ``python -m tests.golden.record``.

Every case is one seeded trial of one agent on one environment, run step by step for at least
``min_steps`` steps (whole episodes).  For each step the file keeps the action, the reward, and
for RL-DT the change flag CH of UPDATE-MODEL (Algorithm 1), the mode it acted in and, where CH
was set, a short digest of the printed trees.  The final trees are kept as text.  R-MAX and
Q-learning keep their actions and rewards.  ``tests/test_golden.py`` replays every case and
compares: a speed-up of the learners must leave all of it identical.

The kick-table cases depend on the shipped kick tables, so every file names the digest (SHA-256)
of the table it was recorded against.  When a table is recalibrated, regenerate the goldens
**with the learner code unchanged** (on the commit before any learner change, or after checking
that no learner changed)::

    python -m tests.golden.record            # every case
    python -m tests.golden.record --check    # only say which files differ from a fresh recording
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym

import rldt_course  # noqa: F401  (registers the environments)
from rldt_course.agents import QLearning, RLDT, RMax
from rldt_course.envs.kick_table import kick_table_path
from rldt_course.experiments import make_agent, trial_seeds

GOLDEN_DIR = Path(__file__).resolve().parent
AGENTS = {"rldt": RLDT, "rmax": RMax, "q_learning": QLearning}
TRIAL = 3  # any trial; not 0, so the seeds are not the ones every other test uses


@dataclass(frozen=True)
class Case:
    """One seeded trial: an agent on an environment for at least ``min_steps`` steps."""

    name: str
    agent: str
    env_id: str
    env_kwargs: dict = field(default_factory=dict)
    min_steps: int = 500

    @property
    def path(self) -> Path:
        return GOLDEN_DIR / f"{self.name}.json"

    @property
    def table(self) -> str | None:
        """The shipped kick table the case runs on (None for the gridworld)."""
        if "PenaltyKickTable" not in self.env_id:
            return None
        return self.env_kwargs.get("table") or "default"


GRID = "rldt_course/GridWorld-v0"
TABLE = "rldt_course/PenaltyKickTable-v0"
FIXED = {"table": "fixed_ball", "ball_offset_mm": 30.0}
RANDOM = {"table": "default", "ball_offset_mm": None}
CASES = [
    Case("gridworld_rldt", "rldt", GRID, {}, 1200),
    Case("gridworld_rmax", "rmax", GRID, {}, 600),
    Case("gridworld_q_learning", "q_learning", GRID, {}, 600),
    Case("fixed_ball_rldt", "rldt", TABLE, FIXED, 800),
    Case("fixed_ball_rmax", "rmax", TABLE, FIXED, 400),
    Case("fixed_ball_q_learning", "q_learning", TABLE, FIXED, 400),
    Case("random_ball_rldt", "rldt", TABLE, RANDOM, 2000),
    Case("random_ball_rmax", "rmax", TABLE, RANDOM, 1000),
    Case("random_ball_q_learning", "q_learning", TABLE, RANDOM, 1000),
]


def table_digest(name: str | None) -> str | None:
    """SHA-256 of a shipped kick table's file (None for no table)."""
    if name is None:
        return None
    return hashlib.sha256(kick_table_path(name).read_bytes()).hexdigest()


def trees_text(agent: RLDT) -> list[str]:
    """RL-DT's trees as printed: one per state feature, then the reward and the termination tree."""
    model = agent.model_
    trees = [*model.feature_trees_, model.reward_tree_, model.termination_tree_]
    return [tree.to_text() for tree in trees]


def short_digest(texts: list[str]) -> str:
    return hashlib.sha256("\n\n".join(texts).encode()).hexdigest()[:16]


def run_case(case: Case) -> dict:
    """Run one case and return what its golden file holds."""
    env = gym.make(case.env_id, disable_env_checker=True, **case.env_kwargs)
    env_seed, agent_seed = trial_seeds(0, TRIAL)
    agent = make_agent(AGENTS[case.agent], env, agent_seed)
    changes: list[bool] = []
    if case.agent == "rldt":
        # Record CH as UPDATE-MODEL returns it (Algorithm 1), without touching the learner.
        update_model = agent.update_model

        def recording_update_model(*args, **kwargs):
            changed = update_model(*args, **kwargs)
            changes.append(bool(changed))
            return changed

        agent.update_model = recording_update_model
    actions, rewards, episode_lengths, tree_digests = [], [], [], {}
    try:
        observation, _ = env.reset(seed=env_seed)
        steps_in_episode = 0
        while True:
            action = agent.act(observation)
            next_observation, reward, terminated, truncated, _ = env.step(action)
            agent.observe(observation, action, reward, next_observation, terminated, truncated)
            actions.append(int(action))
            rewards.append(float(reward))
            steps_in_episode += 1
            if case.agent == "rldt" and changes[-1]:
                tree_digests[str(len(actions) - 1)] = short_digest(trees_text(agent))
            observation = next_observation
            if terminated or truncated:
                episode_lengths.append(steps_in_episode)
                steps_in_episode = 0
                if len(actions) >= case.min_steps:
                    break
                observation, _ = env.reset()
    finally:
        env.close()
    record = {
        "case": case.name, "agent": case.agent, "env_id": case.env_id, "env_kwargs": case.env_kwargs,
        "trial": TRIAL, "env_seed": env_seed, "agent_seed": agent_seed,
        "kick_table": case.table, "kick_table_sha256": table_digest(case.table),
        "n_steps": len(actions), "episode_lengths": episode_lengths,
        "actions": "".join(str(a) for a in actions), "rewards": rewards,
    }
    if case.agent == "rldt":
        record["changes"] = "".join("1" if c else "0" for c in changes)
        record["modes"] = "".join("X" if m == "exploration" else "E" for m in agent.mode_history_)
        record["tree_digests"] = tree_digests  # step -> digest of the printed trees, where CH
        record["final_trees"] = trees_text(agent)
    return record


def load(case: Case) -> dict:
    return json.loads(case.path.read_text())


def write(case: Case, record: dict) -> None:
    # One key per line, each value on one line: small files whose diffs say which part changed.
    lines = [f"  {json.dumps(key)}: {json.dumps(value)}" for key, value in record.items()]
    case.path.write_text("{\n" + ",\n".join(lines) + "\n}\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.golden.record", description=__doc__.splitlines()[0])
    parser.add_argument("cases", nargs="*", help=f"case names (default: all of {[c.name for c in CASES]})")
    parser.add_argument("--check", action="store_true", help="compare with the stored files instead of writing")
    args = parser.parse_args(argv)
    unknown = set(args.cases) - {c.name for c in CASES}
    if unknown:
        parser.error(f"unknown case(s) {sorted(unknown)}; the cases are {[c.name for c in CASES]}")
    differing = 0
    for case in CASES:
        if args.cases and case.name not in args.cases:
            continue
        record = run_case(case)
        if args.check:
            same = case.path.exists() and load(case) == json.loads(json.dumps(record))
            differing += not same
            print(f"{case.name}: {'same' if same else 'DIFFERS'}")
        else:
            write(case, record)
            print(f"{case.name}: {record['n_steps']} steps -> {case.path.relative_to(GOLDEN_DIR.parent.parent)}")
    return 1 if differing else 0


if __name__ == "__main__":
    sys.exit(main())
