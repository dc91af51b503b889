"""The step-parts benchmark (issue 12): its timers leave RL-DT's trial as it is, and its parts add up."""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/ is not part of the package
from benchmarks import bench_step_parts  # noqa: E402
from rldt_course import models, tree_group  # noqa: E402
from rldt_course.agents import RLDT, compiled_act  # noqa: E402
from rldt_course.experiments import run_trial  # noqa: E402

EPISODES = 40


def _trial():
    return run_trial(RLDT, bench_step_parts.ENV_ID, trial=0, n_episodes=EPISODES, env_kwargs=bench_step_parts.ENV_KWARGS)


def test_the_timers_leave_the_trial_as_it_is_and_time_the_compiled_act():
    plain = _trial()
    originals = (RLDT.act, RLDT.observe, models.TreeModel.to_arrays, models._eq3_and_csr, tree_group.entry_point,
                 compiled_act.entry_point)
    with bench_step_parts.timed_parts() as timers:
        timed = _trial()
    pd.testing.assert_frame_equal(timed, plain)
    steps = int(plain["steps"].sum())
    assert timers.calls["act"] == timers.calls["observe"] == steps
    # act took its compiled path (a timer on a method it checks would have sent it down the Python steps): at most
    # one call a step, two where an exploiting step's search finds that it explores now and plans.
    assert 0 < timers.calls["act: compiled act (search, sweeps)"] <= 2 * steps
    assert 0 < timers.calls["observe: the trees' compiled add"] <= steps
    assert timers.calls["act: model rebuild (to_arrays)"] > 0
    assert (RLDT.act, RLDT.observe, models.TreeModel.to_arrays, models._eq3_and_csr, tree_group.entry_point,
            compiled_act.entry_point) == originals


def test_each_part_lies_within_the_part_holding_it():
    figures = bench_step_parts.step_parts(repeats=1, n_episodes=EPISODES)
    for part, (parent, _) in bench_step_parts.PARTS.items():
        assert figures[part] >= 0.0, part
        inside = sum(figures[child] for child, (holder, _) in bench_step_parts.PARTS.items() if holder == part)
        assert inside <= figures[part], part
        if parent is None:
            assert figures[part] < figures["step"]
    assert figures["environment and loop"] > 0.0
    # Some adds regrow a subtree in 40 episodes (the trees learn); one add may regrow several trees' subtrees.
    assert 0.0 < figures["steps whose add regrew a subtree"] <= figures["subtrees regrown a step"]
    assert figures["steps whose add regrew a subtree"] < 1.0
    assert 0.0 < figures["Python around the compiled calls"] < figures["act"] + figures["observe"]
    assert figures["Python around the compiled calls, less the timers"] <= figures["Python around the compiled calls"]
