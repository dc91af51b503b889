"""The interleaved comparison with a git revision (benchmarks/bench_compare.py): each side times its own sources."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/ is not part of the package
from benchmarks import bench_compare  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
needs_git = pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(),
                               reason="needs git and the checkout's history")


@needs_git
@pytest.mark.slow
def test_both_sides_time_their_own_sources_in_interleaved_rounds():
    figures = bench_compare.compare(base="HEAD", agent="q-learning", rounds=2, trials=1, n_episodes=5)
    assert len(figures["rounds"]["base"]) == len(figures["rounds"]["these"]) == 2
    assert all(value > 0.0 for side in ("base", "these") for value in figures["rounds"][side])
    assert figures["steps"]["base"] > 0 and figures["steps"]["these"] > 0
    ratios = [b / a for a, b in zip(figures["rounds"]["base"], figures["rounds"]["these"])]
    assert figures["median of the rounds' ratios"] == pytest.approx(sum(ratios) / 2)
    assert figures["ratio of the medians"] == pytest.approx(figures["these"] / figures["base"])


@needs_git
def test_the_revisions_sources_are_taken_out_and_a_wrong_revision_is_named(tmp_path):
    folder = bench_compare.export_revision("HEAD", tmp_path)
    assert (folder / "rldt_course" / "__init__.py").is_file() and (folder / "rldt_course" / "data").is_dir()
    with pytest.raises(RuntimeError, match="no-such-revision.*commit, branch or tag"):
        bench_compare.export_revision("no-such-revision", tmp_path / "other")


def test_a_process_that_imports_other_sources_is_refused(tmp_path):
    # A folder with no rldt_course of its own: the process imports the installed one, which is not the one given.
    with pytest.raises(RuntimeError, match="imported rldt_course from"):
        bench_compare._run(tmp_path, "q-learning", 1, 1)


def test_bad_arguments_say_what_to_give():
    with pytest.raises(ValueError, match="rl-dt, q-learning"):
        bench_compare.compare(agent="rmax")
    with pytest.raises(ValueError, match="at least 1"):
        bench_compare.compare(rounds=0)


@needs_git
def test_the_command_says_why_it_compared_nothing_and_lets_the_other_benchmarks_run(capsys):
    bench_compare.main(["--base", "no-such-revision"])  # (returns: `python -m benchmarks` goes on to the next)
    assert "nothing compared" in capsys.readouterr().out
