"""Experiment 2's experience stream as RL-DT's trees see it, for timing the trees on real data.

``python -m benchmarks.experience_stream`` records the stream of one RL-DT trial of experiment 2
(``run_trial(RLDT, "rldt_course/PenaltyKickTable-v0", trial=0, n_episodes=1500,
env_kwargs={"ball_offset_mm": None})``) into ``benchmarks/data/experiment2_stream.npz``: per
experience the tree input <a, ball bin, leg bin>, the relative change of each state feature, the
reward and the termination flag, in arrival order.  ``bench_trees`` replays it.  The file is data,
not a golden output: re-recording it after the learner or the kick table changed gives a
different (equally valid) stream.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

import rldt_course  # noqa: F401
from rldt_course.agents import RLDT
from rldt_course.envs.kick_table import kick_table_path
from rldt_course.experiments import run_trial

STREAM_PATH = Path(__file__).resolve().parent / "data" / "experiment2_stream.npz"


def record(path: Path = STREAM_PATH, n_episodes: int = 1500) -> dict:
    """Run the trial and write its stream; return the arrays."""
    experiences: list[tuple] = []

    def recording_agent(env, seed):
        agent = RLDT(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward, seed=seed)
        update_model = agent.update_model

        def update_and_record(state, action, reward, next_state, terminated):
            experiences.append((action, *state, *(n - s for n, s in zip(next_state, state)), reward, terminated))
            return update_model(state, action, reward, next_state, terminated)

        agent.update_model = update_and_record
        return agent

    recording_agent.name = RLDT.name
    run_trial(recording_agent, "rldt_course/PenaltyKickTable-v0", trial=0, n_episodes=n_episodes,
              env_kwargs={"ball_offset_mm": None})
    table = np.array(experiences, dtype=np.float64)
    n_features = (table.shape[1] - 3) // 2
    arrays = {
        "inputs": table[:, : 1 + n_features].astype(np.int16),
        "changes": table[:, 1 + n_features: 1 + 2 * n_features].astype(np.int16),
        "rewards": table[:, -2],
        "terminated": table[:, -1].astype(bool),
        "kick_table_sha256": np.array(table_in_force()),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **arrays)
    return arrays


def load(path: Path = STREAM_PATH) -> dict:
    """The recorded stream: ``inputs`` (n, 1 + features), ``changes`` (n, features), ``rewards``, ``terminated``."""
    with np.load(path) as data:
        return {key: data[key] for key in data.files}


def table_in_force() -> str:
    """SHA-256 of the shipped random-ball kick table, the table a stream recorded today would come from."""
    return hashlib.sha256(kick_table_path("default").read_bytes()).hexdigest()


def stale_warning(stream: dict) -> str | None:
    """Why the stream is not today's experiment-2 workload (recorded against another kick table), or None."""
    recorded = str(stream["kick_table_sha256"])
    if recorded == table_in_force():
        return None
    return (f"the stream was recorded against the kick table {recorded[:12]}..., not the shipped "
            f"{table_in_force()[:12]}...: it times the trees on an older workload; re-record it with "
            "python -m benchmarks.experience_stream")


if __name__ == "__main__":
    arrays = record()
    print(f"{len(arrays['rewards'])} experiences -> {STREAM_PATH}")
