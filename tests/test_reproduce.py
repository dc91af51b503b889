"""The one command: figures, the paper-vs-measured report, the command line."""

import math
import os
import subprocess
import sys
import types
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest

from rldt_course import __main__ as cli
from rldt_course import analysis, figures
from rldt_course.envs.kick_table import KickTable
from rldt_course.envs.penalty_kick import n_leg_bins
from rldt_course.experiments import results_frame
from rldt_course.report import PAPER, reproduce

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def synthetic_kick_table(kicks: int = 40, seed: int = 0) -> KickTable:
    """A kick table shaped like the paper's task: at 30 mm, three shifts out is best; 36-70 mm never scores."""
    rng = np.random.default_rng(seed)
    offsets = np.arange(0.0, 152.0, 2.0)
    shifts = 92.0 + 4.0 * np.arange(n_leg_bins())  # the start, 100 mm, is index 2
    start = 2
    best = np.where(offsets < 36, start + np.round(offsets / 10), start + np.round((offsets - 74) / 12)).astype(int)
    rate = np.zeros((len(offsets), len(shifts)))
    for i, offset in enumerate(offsets):
        if not (36 <= offset < 72 or offset > 132):
            rate[i] = np.maximum(0.0, 0.85 - 0.3 * np.abs(np.arange(len(shifts)) - best[i]))
    kicked = np.full(rate.shape, kicks)
    kicked[:, -1] = 0  # the robot never stands at the outermost position
    goals = rng.binomial(kicked, rate)
    falls = np.zeros_like(goals)
    arrivals = np.full(rate.shape, kicks)
    move_falls = np.zeros_like(arrivals)
    move_falls[:, 0], move_falls[:, -1] = kicks // 2, kicks
    ball_bins = np.zeros(rate.shape + (81,), dtype=np.int64)
    for i, offset in enumerate(offsets):
        for j in range(len(shifts)):
            centre = int(np.clip(60 - offset / 3 - 2 * (j - start), 0, 78))
            ball_bins[i, j, centre], ball_bins[i, j, centre + 1] = kicks // 2, kicks - kicks // 2
    return KickTable(offsets, shifts, np.arange(len(shifts)), start, kicked, goals, kicked - goals - falls, falls,
                     arrivals, move_falls, ball_bins)


@pytest.fixture(scope="module")
def kick_table_path(tmp_path_factory) -> Path:
    return synthetic_kick_table().save(tmp_path_factory.mktemp("table") / "kick_table.npz")


def hand_made_results(algorithms=("RL-DT", "R-MAX", "Q-LEARNING"), trials=3, episodes=12, random_ball=False):
    rng = np.random.default_rng(1)
    rows = []
    for a, algorithm in enumerate(algorithms):
        for trial in range(trials):
            for episode in range(1, episodes + 1):
                goal = rng.random() < 0.3 + 0.2 * a
                rows.append({"algorithm": algorithm, "trial": trial, "episode": episode,
                             "reward": 20.0 if goal else -2.0, "steps": 4, "outcome": "goal" if goal else "miss",
                             "final_leg_mm": 112.0, "ball_offset_mm": float(rng.uniform(0, 130)) if random_ball else 30.0})
    return results_frame(rows)


# --- figures ----------------------------------------------------------------------------------------


def assert_png(path: Path):
    assert path.is_file() and path.read_bytes()[:8] == PNG_SIGNATURE and path.stat().st_size > 10_000


def test_cumulative_reward_figure_draws_one_line_and_band_per_algorithm(tmp_path):
    results = hand_made_results()
    figure = figures.plot_cumulative_reward(results, title="Fig. 5")
    ax = figure.axes[0]
    labels = [line.get_label() for line in ax.get_lines() if not line.get_label().startswith("_")]
    assert labels == ["RL-DT (3 trials)", "R-MAX (3 trials)", "Q-LEARNING (3 trials)"]
    assert len(ax.collections) == 3  # the bands
    rl_dt = ax.get_lines()[0]
    expected = analysis.cumulative_reward(results).query("algorithm == 'RL-DT'")["mean"].to_numpy()
    np.testing.assert_allclose(rl_dt.get_ydata(), expected)
    assert_png(figures.save_figure(figure, tmp_path / "fig5.png"))


def test_scoring_figure_has_bars_per_algorithm_and_the_unscoreable_band(tmp_path):
    results = hand_made_results(random_ball=True)
    table = analysis.scoring_by_ball_position(results, last=6, bin_mm=10.0)
    figure = figures.plot_scoring_by_ball_position(table, last=6, bin_mm=10.0, unscoreable=[(34, 74)])
    ax = figure.axes[0]
    heights = [patch.get_height() for patch in ax.patches if patch.get_height() > 0 and patch.get_width() < 10]
    assert sorted(heights) == sorted(table.loc[table["scoring_pct"] > 0, "scoring_pct"].tolist())
    assert_png(figures.save_figure(figure, tmp_path / "fig7.png"))


def test_fig8_draws_the_robot_trial_from_episode_one(tmp_path):
    simulator = hand_made_results(algorithms=("RL-DT",))
    robot = simulator[simulator["trial"] == 0].assign(episode=lambda rows: rows["episode"] - 1)  # a log from 0
    figure = figures.plot_simulator_and_robot(simulator, robot)
    robot_line = [line for line in figure.axes[0].get_lines() if "real robot" in line.get_label()][0]
    assert robot_line.get_xdata()[0] == 1 and robot_line.get_ydata()[-1] == robot["reward"].sum()
    assert_png(figures.save_figure(figure, tmp_path / "fig8.png"))
    with pytest.raises(ValueError, match="no RL-DT rows"):
        figures.plot_simulator_and_robot(hand_made_results(algorithms=("R-MAX",)))


def test_kick_outcomes_mix_the_neighbouring_calibrated_offsets_as_the_table_env_does():
    table = synthetic_kick_table()
    at_30, at_32 = analysis.kick_outcomes(table, 30.0), analysis.kick_outcomes(table, 32.0)
    i = table.offset_index(30.0)
    np.testing.assert_allclose(at_30["goal"].iloc[:-1], table.goals[i, :-1] / table.kicks[i, :-1])
    between = analysis.kick_outcomes(table, 30.5)  # a quarter of the way to 32 mm
    np.testing.assert_allclose(between["goal"], 0.75 * at_30["goal"] + 0.25 * at_32["goal"])
    # The outermost position was never kicked from: like the env, pool the nearest kicked offsets (none: a fall).
    assert at_30["fall"].iloc[-1] == 1.0 and at_30["move_fall"].iloc[-1] == 1.0 and at_30["move_fall"].iloc[2] == 0.0
    with pytest.raises(ValueError, match="outside the kick table's calibrated range"):
        analysis.kick_outcomes(table, 400.0)


def test_kick_outcomes_match_the_table_env_s_scoring(tmp_path):
    """Kicking at once from the start, the env scores as often as kick_outcomes says (within sampling noise)."""
    import gymnasium as gym

    table = synthetic_kick_table()
    env = gym.make("rldt_course/PenaltyKickTable-v0", table=table, ball_offset_mm=1.0)
    env.reset(seed=0)
    goals = 0
    for _ in range(4000):
        env.reset()
        goals += env.step(2)[4]["outcome"] == "goal"
    start = analysis.kick_outcomes(table, 1.0)["goal"].iloc[table.start_index]
    assert goals / 4000 == pytest.approx(start, abs=0.03)


# --- the report ------------------------------------------------------------------------------------------


def markdown_tables(text: str) -> list[pd.DataFrame]:
    """The Markdown tables of a report as DataFrames (header row -> columns)."""
    tables, block = [], []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            block.append([cell.strip() for cell in line.strip("|").split("|")])
        elif block:
            tables.append(pd.DataFrame(block[2:], columns=block[0]))
            block = []
    return tables


def test_gridworld_report_is_the_same_for_the_same_seed_whatever_the_workers(tmp_path):
    options = dict(env="gridworld", trials=2, fixed_episodes=6, progress=False)
    first = reproduce(tmp_path / "one", jobs=1, **options).read_text()
    second = reproduce(tmp_path / "two", jobs=2, **options).read_text()
    assert first == second
    assert "Paper" in first and "Measured" in first
    assert_png(tmp_path / "one" / "gridworld_cumulative_reward.png")
    other_seed = reproduce(tmp_path / "three", jobs=1, seed=1, **options).read_text()
    assert other_seed != first


@pytest.fixture(scope="module")
def penalty_kick_report(tmp_path_factory, kick_table_path):
    out = tmp_path_factory.mktemp("report")
    path = reproduce(out, quick=True, trials=3, fixed_episodes=12, random_episodes=16, jobs=1, progress=False,
                     kick_table=kick_table_path)
    return out, path.read_text()


def test_penalty_kick_report_writes_every_figure_and_the_results(penalty_kick_report):
    out, _ = penalty_kick_report
    for name in ("fig5_cumulative_reward_fixed_ball", "fig6_cumulative_reward_random_ball",
                 "fig7_scoring_by_ball_position", "fig8_simulator_and_robot"):
        assert_png(out / f"{name}.png")
    assert len(list((out / "experiment1").glob("*-trial*.csv"))) == 9
    assert len(list((out / "experiment2").glob("*-trial*.csv"))) == 9
    assert (out / "timings.json").is_file() and (out / "tables" / "policy_values_30mm.csv").is_file()


def test_report_puts_paper_and_measured_numbers_in_separate_columns(penalty_kick_report, kick_table_path):
    _, text = penalty_kick_report
    tables = markdown_tables(text)
    best = next(t for t in tables if "Paper: leg (mm)" in t.columns)
    assert best["Paper: leg (mm)"].tolist() == ["112", "108"] and best["Paper: scoring"].tolist() == ["85 %", "75 %"]
    # The measured best policies are the synthetic table's, computed here independently.
    from rldt_course.envs.kick_table import load_kick_table

    table = load_kick_table(kick_table_path)
    values = analysis.policy_values(analysis.kick_outcomes(table, 30.0), 100.0)
    assert best["Measured: leg (mm)"].tolist() == [f"{leg:.0f}" for leg in values["leg_mm"].head(2)]
    assert best["Measured: reward/episode"].tolist() == [f"{v:.2f}" for v in values["expected_reward"].head(2)]
    finals = next(t for t in tables if "Paper: final policy one of the two best" in t.columns)
    assert finals["Paper: final policy one of the two best"].tolist() == ["28/30", "30/30", "18/30"]
    assert all(cell.endswith("/3") for cell in finals.iloc[:, -1])  # measured over this run's 3 trials
    claims = next(t for t in tables if list(t.columns) == ["Claim", "Paper", "Measured", "Verdict"])
    assert set(claims["Verdict"]) <= {"agrees", "**differs**", "—"} and len(claims) >= 10
    for claim in claims[claims["Verdict"] == "**differs**"]["Claim"]:
        assert f"- {claim}" in text  # every disagreement is listed in words


def test_quick_mode_says_so(penalty_kick_report, tmp_path):
    _, text = penalty_kick_report
    assert "**Quick mode.**" in text and "3 trials x 12 episodes" in text
    full = reproduce(tmp_path, env="gridworld", trials=2, fixed_episodes=4, jobs=1, progress=False).read_text()
    assert "Quick mode" not in full


def test_a_real_robot_log_joins_fig8(tmp_path, kick_table_path):
    robot = hand_made_results(algorithms=("RL-DT",), trials=1, episodes=10)
    log = tmp_path / "robot.csv"
    robot.to_csv(log, index=False)
    text = reproduce(tmp_path / "out", trials=2, fixed_episodes=10, random_episodes=4, jobs=1, progress=False,
                     kick_table=kick_table_path, robot_log=log).read_text()
    assert "real robot's trial (10 episodes) ends at" in text and "over their first 10 episodes" in text
    with pytest.raises(FileNotFoundError, match="no robot log"):
        reproduce(tmp_path / "out", trials=2, robot_log=tmp_path / "missing.csv", kick_table=kick_table_path)


def test_results_of_another_kick_table_are_not_resumed(penalty_kick_report, tmp_path):
    out, _ = penalty_kick_report
    other = synthetic_kick_table(seed=1).save(tmp_path / "recalibrated.npz")
    with pytest.raises(ValueError, match="another kick table"):
        reproduce(out, quick=True, trials=3, fixed_episodes=12, random_episodes=16, jobs=1, progress=False,
                  kick_table=other)


def test_experiment_1_runs_on_its_own_fixed_ball_table(tmp_path, kick_table_path):
    """fixed_ball_table: experiment 1 and its policy analysis use it, experiment 2 the big table."""
    import json

    from rldt_course.envs.kick_table import load_kick_table

    fixed = synthetic_kick_table(seed=7)
    fixed.goals[:, :] = 0
    fixed.goals[:, 5] = fixed.kicks[:, 5]  # only 3 shifts out scores, every time
    fixed.misses[:] = fixed.kicks - fixed.goals - fixed.kick_falls
    fixed_path = fixed.save(tmp_path / "fixed.npz")
    out = tmp_path / "out"
    text = reproduce(out, quick=True, trials=2, fixed_episodes=8, random_episodes=6, jobs=1, progress=False,
                     kick_table=kick_table_path, fixed_ball_table=fixed_path).read_text()
    first = json.loads((out / "experiment1" / "rl-dt-run.json").read_text())["env_kwargs"]
    second = json.loads((out / "experiment2" / "rl-dt-run.json").read_text())["env_kwargs"]
    assert Path(first["table"]) == fixed_path.resolve() and Path(second["table"]) == Path(kick_table_path).resolve()
    best = next(t for t in markdown_tables(text) if "Paper: leg (mm)" in t.columns)
    assert best["Measured: leg (mm)"].iloc[0] == f"{load_kick_table(fixed_path).foot_shifts_mm[5]:.0f}"
    assert best["Measured: scoring"].iloc[0] == "100 %"
    assert "`fixed.npz`" in text
    # By default experiment 1 samples the shipped fixed-ball table; the shipped tables go by name, so a
    # run folder does not depend on where the checkout lives.
    default = tmp_path / "default"
    reproduce(default, trials=1, fixed_episodes=3, random_episodes=3, jobs=1, progress=False)
    first = json.loads((default / "experiment1" / "rl-dt-run.json").read_text())["env_kwargs"]
    second = json.loads((default / "experiment2" / "rl-dt-run.json").read_text())["env_kwargs"]
    assert first == {"ball_offset_mm": 30.0, "table": "fixed_ball"} and second == {"ball_offset_mm": None}


@pytest.mark.physics
@pytest.mark.slow
def test_pybullet_experiment_1_places_the_ball_exactly(tmp_path):
    """--env pybullet: experiment 1 kicks the PyBullet Nao with the ball placed without noise, experiment 2 with it."""
    import json

    pytest.importorskip("rldt_course.nao.robot")
    out = tmp_path / "physics"
    text = reproduce(out, env="pybullet", trials=1, fixed_episodes=2, random_episodes=1, jobs=1,
                     progress=False).read_text()
    first = json.loads((out / "experiment1" / "rl-dt-run.json").read_text())
    second = json.loads((out / "experiment2" / "rl-dt-run.json").read_text())
    assert first["env_id"] == "rldt_course/NaoPenaltyKick-v0"
    assert first["env_kwargs"] == {"ball_offset_mm": 30.0, "ball_jitter_mm": 0.0}
    assert second["env_kwargs"] == {"ball_offset_mm": None}
    results = pd.concat(pd.read_csv(path) for path in (out / "experiment1").glob("*-trial*.csv"))
    assert len(results) == 3 * 2 and set(results["ball_offset_mm"]) == {30.0}
    assert "(`--env pybullet`)" in text


# --- the command line -------------------------------------------------------------------------------------


def test_bad_env_is_a_clear_command_line_error(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["reproduce", "--env", "webots"])
    assert exit_.value.code == 2
    error = capsys.readouterr().err
    assert "invalid choice: 'webots'" in error and "table" in error and "pybullet" in error


@pytest.mark.parametrize("arguments, message", [
    (["--trials", "0"], "must be at least 1"),
    (["--jobs", "0"], "-1 for every core"),
    (["--seed", "-3"], "non-negative"),
    (["--robot-log", "/nonexistent/robot.csv"], "no robot log"),
])
def test_bad_options_are_clear_errors(capsys, tmp_path, arguments, message):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["reproduce", "--out", str(tmp_path), *arguments])
    assert exit_.value.code == 2 and message in capsys.readouterr().err


def test_unknown_command_and_help(capsys):
    assert cli.main(["train"]) == 2
    assert "unknown command 'train'" in capsys.readouterr().err
    assert cli.main(["--help"]) == 0 and "reproduce" in capsys.readouterr().out


def test_calibrate_dispatches_to_the_calibration_module(monkeypatch):
    seen = []
    fake = types.ModuleType("rldt_course.calibration")
    fake.main = lambda argv: seen.append(argv) or 0
    monkeypatch.setitem(sys.modules, "rldt_course.calibration", fake)
    import rldt_course

    monkeypatch.setattr(rldt_course, "calibration", fake, raising=False)
    assert cli.main(["calibrate", "--kicks", "3"]) == 0
    assert seen == [["--kicks", "3"]]


@pytest.mark.slow
def test_reproduce_quick_end_to_end(tmp_path):
    """The README's main job, on tiny sizes, as a user runs it: a fresh process on the shipped kick table."""
    out = tmp_path / "results"
    command = [sys.executable, "-m", "rldt_course", "reproduce", "--quick", "--trials", "2", "--fixed-episodes", "15",
               "--random-episodes", "20", "--out", str(out), "--jobs", "2", "--no-progress"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "MPLBACKEND": "Agg"})
    assert done.returncode == 0, done.stderr
    assert f"wrote {out / 'report.md'}" in done.stdout
    text = (out / "report.md").read_text()
    assert "## Experiment 1" in text and "## Experiment 2" in text and "## Fig. 8" in text
    assert len(list(out.glob("fig*.png"))) == 4
    # A rerun resumes from the trials on disk and gives the same report.
    again = subprocess.run(command, capture_output=True, text=True, timeout=300, env={**os.environ, "MPLBACKEND": "Agg"})
    assert again.returncode == 0 and (out / "report.md").read_text() == text


# --- the pipeline's stages and R-MAX's M --------------------------------------------------------------------


def test_each_stage_reruns_alone_and_renders_the_same_report(penalty_kick_report):
    """analyse and render read only what the earlier stages left on disk, and give the same report."""
    out, text = penalty_kick_report
    numbers = (out / "numbers.json").read_text()
    (out / "report.md").unlink()
    (out / "fig5_cumulative_reward_fixed_ball.png").unlink()
    assert reproduce(out, stage="render").read_text() == text
    assert_png(out / "fig5_cumulative_reward_fixed_ball.png")
    assert reproduce(out, stage="analyse").read_text() == text
    assert (out / "numbers.json").read_text() == numbers
    with pytest.raises(ValueError, match="stage='draw'"):
        reproduce(out, stage="draw")
    with pytest.raises(FileNotFoundError, match="numbers.json"):
        reproduce(out / "empty", stage="render")


def test_the_m_sweep_runs_experiment_1_for_every_m_and_the_default_is_recorded(penalty_kick_report):
    import json

    from rldt_course.section_vi import config

    out, text = penalty_kick_report
    record = json.loads((out / "experiment1" / "r-max-run.json").read_text())
    assert record["agent_kwargs"] == {"known_threshold": config.RMAX_KNOWN_THRESHOLD}
    for m in config.M_SWEEP:
        sweep = json.loads((out / "experiment1_m_sweep" / f"r-max-m-{m}-run.json").read_text())
        assert sweep["agent_kwargs"] == {"known_threshold": m} and sweep["env_kwargs"] == record["env_kwargs"]
    table = next(t for t in markdown_tables(text) if "Measured: final policies (leg mm: trials)" in t.columns)
    assert table["M"].tolist() == [f"{m}" + (" (default)" if m == config.RMAX_KNOWN_THRESHOLD else "")
                                   for m in config.M_SWEEP]
    # The default M's row is experiment 1's R-MAX: the same seeds, so the same numbers.
    exp1 = next(t for t in markdown_tables(text) if "Paper: final policy one of the two best" in t.columns)
    default = table[table["M"].str.endswith("(default)")].iloc[0]
    assert default.iloc[1] == exp1.loc[exp1["Algorithm"].str.startswith("R-MAX")].iloc[0, 1]
    # The reason for the default is written before the results, with the chances computed.
    assert text.index("chosen before any result was seen") < text.index("![M sweep]")
    assert f"{100 * config.write_off_chance(2):.2g} % for M = 2" in text


def test_m_sets_the_visits_after_which_rmax_knows_a_state_action():
    from rldt_course.section_vi import config

    assert config.smallest_reliable_m(0.01, 0.15) == 3 and config.write_off_chance(3, 0.15) < 0.01 < config.write_off_chance(2, 0.15)
    rmax = [agent for agent in config.agents(5) if agent.name == "R-MAX"][0]
    assert rmax.agent_kwargs == {"known_threshold": 5}
    assert [agent.name for agent in config.m_sweep_agents((1, 2))] == ["R-MAX (M = 1)", "R-MAX (M = 2)"]


def test_every_claim_that_differs_has_a_measured_reason_in_words(penalty_kick_report):
    """Each claim names a reason the render stage can put into words, and the final-policy and
    random-ball ranking claims carry theirs (computed from the run, never prose)."""
    import json

    from rldt_course.section_vi import render

    numbers = json.loads((penalty_kick_report[0] / "numbers.json").read_text())
    keys = {claim["reason"] for claim in numbers["claims"]} - {None}
    assert keys <= set(render.REASONS), keys - set(render.REASONS)
    assert keys <= set(numbers["reasons"]), keys - set(numbers["reasons"])
    by_claim = {claim["claim"]: claim["reason"] for claim in numbers["claims"]}
    assert by_claim["RL-DT has the highest cumulative reward, random ball"] == "ranking"
    for key in keys:
        assert render.REASONS[key](numbers["reasons"][key]), key
    ranking = render.REASONS["ranking"](numbers["reasons"]["ranking"])[0]
    for name, summary in numbers["experiment_2"]["summaries"].items():
        assert f"{name} {summary['mean']:.0f} [" in ranking
