"""The benchmarks' recorded data is today's workload: experiment 2's experience stream comes from the shipped table."""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/ is not part of the package
from benchmarks import experience_stream  # noqa: E402
from rldt_course.envs.kick_table import FALL_REWARD, GOAL_REWARD, KICK, kick_table_path  # noqa: E402


def test_the_recorded_stream_comes_from_the_shipped_random_ball_table():
    stream = experience_stream.load()
    shipped = hashlib.sha256(kick_table_path("default").read_bytes()).hexdigest()
    assert str(stream["kick_table_sha256"]) == shipped, experience_stream.stale_warning(stream)
    assert experience_stream.stale_warning(stream) is None


def test_a_stream_from_another_table_is_reported_with_the_command_that_records_it_again():
    stream = {**experience_stream.load(), "kick_table_sha256": np.array("0" * 64)}
    warning = experience_stream.stale_warning(stream)
    assert "000000000000" in warning and "python -m benchmarks.experience_stream" in warning


def test_the_stream_is_consistent_with_the_kick_task():
    stream = experience_stream.load()
    n = len(stream["rewards"])
    assert stream["inputs"].shape == (n, 3) and stream["changes"].shape == (n, 2) and stream["terminated"].shape == (n,)
    # Actions are 0..2 (KICK = 2); only a kick scores, and a MOVE ends the episode only by a fall.
    actions, ended = stream["inputs"][:, 0], stream["terminated"]
    assert set(np.unique(actions)) <= {0, 1, 2}
    assert (actions[stream["rewards"] == GOAL_REWARD] == KICK).all()
    assert (stream["rewards"][ended & (actions != KICK)] == FALL_REWARD).all()
    assert ended[actions == KICK].all()
