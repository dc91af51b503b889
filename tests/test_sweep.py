"""The sweep command: a TOML spec checked before anything runs, a tidy results table, a summary, resuming,
and the same bytes on one core as on a Dask LocalCluster."""

from __future__ import annotations

import textwrap
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from rldt_course import experiments, sweep, sweep_summary
from rldt_course.__main__ import main

ROOT = Path(__file__).resolve().parents[1]
# The issue's spec, as written (also shipped as sweeps/gridworld_rmax_m.toml).
ISSUE_SPEC = """\
env = "rldt_course/GridWorld-v0"
trials = 4
episodes = 30
seed = 0
[[agent]]
name = "RL-DT"
class = "RLDT"
[[agent]]
name = "R-MAX M=1"
class = "RMax"
kwargs = { known_threshold = 1 }
[[agent]]
name = "R-MAX M=3"
class = "RMax"
kwargs = { known_threshold = 3 }
"""


def write(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_the_shipped_example_is_the_issues_spec():
    shipped = (ROOT / "sweeps" / "gridworld_rmax_m.toml").read_text()
    assert sweep.parse_spec(tomllib.loads(shipped)) == sweep.parse_spec(tomllib.loads(ISSUE_SPEC))


def test_the_issue_spec_parses_into_three_points(tmp_path):
    spec = sweep.load_spec(write(tmp_path, ISSUE_SPEC))
    assert [p.name for p in spec.points] == ["RL-DT", "R-MAX M=1", "R-MAX M=3"]
    assert spec.points[2].agent.kwargs == {"known_threshold": 3}
    assert (spec.trials, spec.episodes, spec.seed, spec.baseline) == (4, 30, 0, "RL-DT")


@pytest.mark.parametrize("change, message", [
    (("trials = 4", "trials = 4\nepisodez = 3"), "unknown key ['episodez']"),
    (('class = "RMax"\nkwargs = { known_threshold = 1 }', 'class = "RMaxx"'), "'RMaxx' is not an agent class"),
    (("known_threshold = 3", "known_treshold = 3"), "takes no argument ['known_treshold']"),
    (("known_threshold = 3", "known_threshold = 0"), "known_threshold=0 must be a positive integer"),
    (('env = "rldt_course/GridWorld-v0"', 'env = "rldt_course/NoSuchWorld-v0"'), "unknown environment"),
    (("trials = 4", "trials = 0"), "trials = 0 must be a positive whole number"),
    (('name = "R-MAX M=3"', 'name = "R-MAX M=1"'), "two [[agent]] tables have the name 'R-MAX M=1'"),
    (("seed = 0", 'seed = 0\nbaseline = "Q"'), "baseline = 'Q' is not one of"),
    (('[[agent]]\nname = "RL-DT"', '[[agent]]\nnome = "RL-DT"'), "unknown key ['nome']"),
])
def test_a_bad_spec_is_a_clear_error_before_anything_runs(tmp_path, change, message):
    old, new = change
    assert old in ISSUE_SPEC
    path = write(tmp_path, ISSUE_SPEC.replace(old, new, 1))
    with pytest.raises(sweep.SpecError) as raised:
        sweep.load_spec(path)
    assert message in str(raised.value)
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exited:
        main(["sweep", str(path), "--out", str(out), "--no-progress"])
    assert exited.value.code == 2 and not out.exists()  # nothing ran, nothing was written


def test_bad_env_kwargs_are_caught_before_anything_runs(tmp_path):
    # [[env]] tables come after the top-level keys in TOML.
    text = ISSUE_SPEC.replace('env = "rldt_course/GridWorld-v0"\n', "") + \
        '[[env]]\nid = "rldt_course/GridWorld-v0"\nkwargs = { widht = 4 }\n'
    path = write(tmp_path, text)
    with pytest.raises(sweep.SpecError, match="widht"):
        sweep.load_spec(path)


def test_env_tables_sweep_environments_too(tmp_path):
    text = ISSUE_SPEC.replace('env = "rldt_course/GridWorld-v0"\n', "").replace("trials = 4", "trials = 2") \
        .replace("episodes = 30", "episodes = 3") + textwrap.dedent("""\
        [[env]]
        id = "rldt_course/GridWorld-v0"
        name = "5x5"
        [[env]]
        id = "rldt_course/GridWorld-v0"
        name = "5x5 short"
        kwargs = { max_steps = 10 }
        """)
    spec = sweep.load_spec(write(tmp_path, text))
    assert [p.name for p in spec.points][:4] == ["RL-DT on 5x5", "R-MAX M=1 on 5x5", "R-MAX M=3 on 5x5", "RL-DT on 5x5 short"]
    results = sweep.run_sweep(spec, tmp_path / "out", progress=False)
    assert results["point"].nunique() == 6 and len(results) == 6 * 2 * 3
    assert results.loc[results["point"].str.endswith("short"), "steps"].max() <= 10
    numbers = sweep_summary.analyse(results, spec)
    assert {c.baseline for c in numbers.comparisons} == {"RL-DT on 5x5", "RL-DT on 5x5 short"}
    summary = sweep_summary.write_summary(results, spec, tmp_path / "out").read_text()
    assert "## 5x5\n" in summary and "## 5x5 short\n" in summary and (tmp_path / "out" / "cumulative_reward.png").exists()


@pytest.mark.slow
def test_the_issue_spec_runs_and_writes_a_tidy_table_a_summary_and_a_figure(tmp_path):
    path = write(tmp_path, ISSUE_SPEC)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--jobs", "1", "--no-progress"]) == 0
    results = pd.read_csv(out / "results.csv")
    assert list(results.columns) == ["point", "trial", "episode", "reward", "steps"]
    assert results.groupby("point", sort=False).size().to_dict() == {"RL-DT": 120, "R-MAX M=1": 120, "R-MAX M=3": 120}
    assert sorted(results["trial"].unique()) == [0, 1, 2, 3] and results["episode"].max() == 30
    summary = (out / "summary.md").read_text()
    for needle in ("Cumulative reward at episode 30", "Episode learned", "Against the baseline 'RL-DT'", "R-MAX M=3",
                   "cumulative_reward.png"):
        assert needle in summary
    assert (out / "cumulative_reward.png").stat().st_size > 10_000
    # The summary's numbers are the analysis module's, on the same table.
    curves = experiments.load_results(out / "trials" / "r-max-m-3")
    numbers = sweep_summary.analyse(results, sweep.load_spec(path))
    m3 = next(p for p in numbers.points if p.point == "R-MAX M=3")
    assert m3.cumulative_mean == pytest.approx(curves.groupby("trial")["reward"].sum().mean())


def test_an_interrupted_sweep_resumes_from_its_finished_trials(tmp_path, monkeypatch):
    spec = sweep.parse_spec(tomllib.loads(ISSUE_SPEC.replace("episodes = 30", "episodes = 4")))
    out = tmp_path / "out"
    calls = []
    real = experiments.run_trial

    def interrupted(*args, **kwargs):
        if len(calls) == 5:
            raise KeyboardInterrupt  # as if the user pressed Ctrl-C during the sixth trial
        calls.append((kwargs["algorithm"], kwargs["trial"]))
        return real(*args, **kwargs)

    monkeypatch.setattr(experiments, "run_trial", interrupted)
    with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(spec, out, progress=False)
    assert not (out / "results.csv").exists()
    calls.clear()
    monkeypatch.setattr(experiments, "run_trial", lambda *a, **k: (calls.append((k["algorithm"], k["trial"])), real(*a, **k))[1])
    resumed = sweep.run_sweep(spec, out, progress=False)
    assert calls == [("R-MAX M=1", 1), ("R-MAX M=1", 2), ("R-MAX M=1", 3)] + [("R-MAX M=3", t) for t in range(4)]
    monkeypatch.setattr(experiments, "run_trial", real)
    fresh = sweep.run_sweep(spec, tmp_path / "fresh", progress=False)
    assert (out / "results.csv").read_bytes() == (tmp_path / "fresh" / "results.csv").read_bytes()
    pd.testing.assert_frame_equal(resumed, fresh)


@pytest.mark.slow
def test_a_local_dask_cluster_gives_the_same_bytes_as_one_core(tmp_path):
    distributed = pytest.importorskip("distributed")
    path = write(tmp_path, ISSUE_SPEC)
    spec = sweep.load_spec(path)
    sweep.run_sweep(spec, tmp_path / "one", n_jobs=1, progress=False)
    with sweep.dask_backend(local_cluster=2) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        assert all(address.startswith("tcp://127.0.0.1:") for address in client.scheduler_info()["workers"])
        with distributed.get_task_stream(client) as stream:
            sweep.run_sweep(spec, tmp_path / "cluster", n_jobs=-1, progress=False)
    # The trials ran on the cluster's two workers, not in this process.
    assert len({task["worker"] for task in stream.data}) == 2
    one = (tmp_path / "one" / "results.csv").read_bytes()
    assert len(one.splitlines()) == 1 + 3 * 4 * 30
    assert (tmp_path / "cluster" / "results.csv").read_bytes() == one


def test_the_command_line_starts_a_local_cluster(tmp_path):
    pytest.importorskip("distributed")
    path = write(tmp_path, ISSUE_SPEC.replace("trials = 4", "trials = 2").replace("episodes = 30", "episodes = 3"))
    assert main(["sweep", str(path), "--out", str(tmp_path / "one"), "--no-progress"]) == 0
    assert main(["sweep", str(path), "--out", str(tmp_path / "two"), "--local-cluster", "2", "--no-progress"]) == 0
    assert (tmp_path / "one" / "results.csv").read_bytes() == (tmp_path / "two" / "results.csv").read_bytes()


def test_no_scheduler_at_an_address_is_a_clear_error():
    pytest.importorskip("distributed")
    with pytest.raises(ConnectionError, match="no Dask scheduler answered at tcp://127.0.0.1:1"):
        with sweep.dask_backend(scheduler="tcp://127.0.0.1:1", timeout_s=2):
            pass
