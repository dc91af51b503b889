"""The learners reproduce their golden outputs exactly (tests/golden/, recorded by ``python -m tests.golden.record``).

A change that makes RL-DT faster must leave its trees, its change flags CH, its modes and its
actions identical, step for step; R-MAX and Q-learning must keep their actions.
"""

from __future__ import annotations

import pytest

from golden.record import CASES, load, run_case, table_digest  # tests/ is on the path, as for exercise_cases

pytestmark = pytest.mark.slow


def first_difference(expected, actual) -> str:
    for step, (e, a) in enumerate(zip(expected, actual)):
        if e != a:
            return f"first at step {step}: expected {e!r}, got {a!r}"
    return f"lengths differ: expected {len(expected)}, got {len(actual)}"


@pytest.mark.parametrize("case", CASES, ids=[case.name for case in CASES])
def test_golden_run_is_reproduced_exactly(case):
    golden = load(case)
    if golden["kick_table_sha256"] != table_digest(case.table):
        pytest.fail(
            f"{case.path.name} was recorded against the kick table {case.table!r} with SHA-256 "
            f"{golden['kick_table_sha256'][:12]}..., but the table has changed: regenerate the goldens with the "
            "learner code unchanged: python -m tests.golden.record"
        )
    record = run_case(case)
    for key in ("actions", "rewards", "changes", "modes", "episode_lengths"):
        if key in golden:
            assert record[key] == golden[key], f"{case.name}: {key} differ, {first_difference(golden[key], record[key])}"
    if "tree_digests" in golden:
        assert record["final_trees"] == golden["final_trees"], f"{case.name}: the final trees differ"
        assert record["tree_digests"] == golden["tree_digests"], (
            f"{case.name}: the trees differ after some update, first at step "
            f"{min((int(s) for s in set(golden['tree_digests']) ^ set(record['tree_digests'])), default=None)} "
            "or where the digests differ"
        )
    assert record == golden
