"""The experiment runner: the results table, seeding independent of workers, resuming interrupted runs."""

import numpy as np
import pandas as pd
import pytest

import rldt_course  # noqa: F401  (registers the environments)
from rldt_course.agents.q_learning import QLearning
from rldt_course.agents.rmax import RMax
from rldt_course.envs.gridworld import GridWorldEnv
from rldt_course.experiments import (
    COLUMNS,
    load_results,
    make_agent,
    run_comparison,
    run_trials,
    trial_path,
    trial_seeds,
)

GRID = "rldt_course/GridWorld-v0"


def quick(agent=QLearning, **options):
    options.setdefault("n_trials", 3)
    options.setdefault("n_episodes", 6)
    options.setdefault("n_jobs", 1)
    options.setdefault("progress", False)
    return run_trials(agent, GRID, **options)


def test_table_has_exactly_the_columns_one_row_per_trial_and_episode():
    results = quick(n_trials=3, n_episodes=5)
    assert tuple(results.columns) == COLUMNS
    assert len(results) == 15
    assert sorted(set(zip(results["trial"], results["episode"]))) == [(t, e) for t in range(3) for e in range(1, 6)]
    assert set(results["algorithm"]) == {"Q-LEARNING"}
    assert results["reward"].dtype == np.float64 and results["steps"].dtype == np.int64
    # The gridworld has no leg and no ball, and reports no outcome of its own.
    assert results["final_leg_mm"].isna().all() and results["ball_offset_mm"].isna().all()
    assert set(results["outcome"]) <= {"terminated", "truncated"}


def test_outcomes_say_terminated_or_truncated_for_an_env_without_outcome():
    # Three steps can never reach the goal: every episode is cut by the time limit.
    results = quick(env_kwargs={"max_steps": 3})
    assert (results["outcome"] == "truncated").all() and (results["steps"] == 3).all()
    assert (results["reward"] == -3.0).all()
    done = quick(agent=RMax, n_episodes=30)
    assert "terminated" in set(done["outcome"])


def test_rows_match_running_the_episodes_by_hand():
    results = quick(n_trials=1, n_episodes=4)
    env_seed, agent_seed = trial_seeds(0, 0)
    env = GridWorldEnv()
    agent = QLearning(env.observation_space, env.action_space, seed=agent_seed)
    from rldt_course.experiments import run_episode

    rewards = [run_episode(env, agent, seed=env_seed if i == 0 else None).reward for i in range(4)]
    assert results["reward"].tolist() == rewards


def test_results_do_not_depend_on_the_number_of_workers():
    one = quick(agent=RMax, n_trials=4, n_episodes=8, n_jobs=1)
    two = quick(agent=RMax, n_trials=4, n_episodes=8, n_jobs=2)
    pd.testing.assert_frame_equal(one, two)


def test_same_seed_same_results_other_seed_other_results():
    first, again = quick(seed=3), quick(seed=3)
    pd.testing.assert_frame_equal(first, again)
    assert not quick(seed=4)["reward"].equals(first["reward"])


def test_a_trial_depends_only_on_the_seed_and_its_number():
    few, more = quick(n_trials=2), quick(n_trials=4)
    pd.testing.assert_frame_equal(few, more[more["trial"] < 2].reset_index(drop=True))
    assert trial_seeds(0, 1) != trial_seeds(0, 2) != trial_seeds(1, 1)


def test_rmax_comes_from_the_env_unless_agent_kwargs_says_otherwise():
    env = GridWorldEnv()
    assert make_agent(RMax, env, seed=0).rmax == env.max_reward == 10.0
    assert make_agent(RMax, env, seed=0, agent_kwargs={"rmax": 3.0}).rmax == 3.0
    assert make_agent(RMax, env, seed=0, agent_kwargs={"known_threshold": 4}).known_threshold == 4


def test_a_factory_gets_the_env_and_the_trial_seed_and_names_the_rows():
    seen = []

    def factory(env, seed):
        seen.append(seed)
        return QLearning(env.observation_space, env.action_space, seed=seed, epsilon=0.5)

    results = quick(agent=factory, n_trials=2)
    assert set(results["algorithm"]) == {"Q-LEARNING"}  # the built agent's name
    assert seen[-2:] == [trial_seeds(0, 0)[1], trial_seeds(0, 1)[1]]
    named = quick(agent=factory, n_trials=1, algorithm="Q eps 0.5")
    assert set(named["algorithm"]) == {"Q eps 0.5"}


def test_run_comparison_stacks_the_algorithms():
    results = run_comparison([QLearning, RMax], GRID, n_trials=2, n_episodes=3, n_jobs=1, progress=False)
    assert list(dict.fromkeys(results["algorithm"])) == ["Q-LEARNING", "R-MAX"]
    assert len(results) == 12


def test_trials_are_written_as_they_finish_and_read_back(tmp_path):
    results = quick(n_trials=3, out_dir=tmp_path)
    files = sorted(p.name for p in tmp_path.glob("*.csv"))
    assert files == ["q-learning-trial000.csv", "q-learning-trial001.csv", "q-learning-trial002.csv"]
    pd.testing.assert_frame_equal(load_results(tmp_path), results)
    pd.testing.assert_frame_equal(load_results(trial_path(tmp_path, "Q-LEARNING", 1)),
                                  results[results["trial"] == 1].reset_index(drop=True))


def failing_in_trial(bad_trial, error=RuntimeError):
    """A Q-learning factory that breaks when it is built for ``bad_trial`` (known by its seed)."""
    bad_seed = trial_seeds(0, bad_trial)[1]

    def factory(env, seed):
        if seed == bad_seed:
            raise error("the robot's battery ran out")
        return QLearning(env.observation_space, env.action_space, seed=seed)

    factory.name = "Q-LEARNING"
    return factory


def counting_factory(calls):
    def factory(env, seed):
        calls.append(seed)
        return QLearning(env.observation_space, env.action_space, seed=seed)

    factory.name = "Q-LEARNING"
    return factory


def test_a_crash_keeps_the_finished_trials_and_a_rerun_runs_only_the_missing_ones(tmp_path):
    with pytest.raises(RuntimeError, match="battery") as caught:
        quick(agent=failing_in_trial(3), n_trials=6, out_dir=tmp_path)
    assert "trial 3 of Q-LEARNING" in " ".join(caught.value.__notes__)
    assert sorted(p.name for p in tmp_path.glob("*-trial*.csv")) == [f"q-learning-trial00{t}.csv" for t in range(3)]
    calls = []
    resumed = quick(agent=counting_factory(calls), n_trials=6, out_dir=tmp_path)
    assert calls == [trial_seeds(0, t)[1] for t in (3, 4, 5)]  # only the missing trials ran
    pd.testing.assert_frame_equal(resumed, quick(n_trials=6))  # the same as one uninterrupted run


def test_an_interrupted_run_with_workers_resumes(tmp_path):
    with pytest.raises(RuntimeError, match="battery") as caught:
        quick(agent=failing_in_trial(0), n_trials=4, n_jobs=2, out_dir=tmp_path)
    assert "trial 0 of Q-LEARNING" in " ".join(getattr(caught.value, "__notes__", []))
    resumed = quick(n_trials=4, n_jobs=2, out_dir=tmp_path)
    pd.testing.assert_frame_equal(resumed, quick(n_trials=4))


def test_ctrl_c_keeps_the_finished_trials(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        quick(agent=failing_in_trial(2, KeyboardInterrupt), n_trials=4, out_dir=tmp_path)
    assert len(list(tmp_path.glob("*-trial*.csv"))) == 2
    calls = []
    quick(agent=counting_factory(calls), n_trials=4, out_dir=tmp_path)
    assert len(calls) == 2


def test_a_damaged_trial_file_is_run_again(tmp_path):
    full = quick(n_trials=2, out_dir=tmp_path)
    path = trial_path(tmp_path, "Q-LEARNING", 1)
    path.write_text(path.read_text().splitlines()[0] + "\nQ-LEARNING,1,1,-1.0\n")  # cut short
    calls = []
    again = quick(agent=counting_factory(calls), n_trials=2, out_dir=tmp_path)
    assert calls == [trial_seeds(0, 1)[1]]
    pd.testing.assert_frame_equal(again, full)


def test_an_out_dir_of_another_set_up_is_refused(tmp_path):
    quick(n_trials=1, out_dir=tmp_path)
    with pytest.raises(ValueError, match="n_episodes"):
        quick(n_trials=1, n_episodes=9, out_dir=tmp_path)
    with pytest.raises(ValueError, match="seed"):
        quick(n_trials=1, seed=5, out_dir=tmp_path)


@pytest.mark.parametrize(
    "options, error, message",
    [
        ({"n_trials": 0}, ValueError, "n_trials"),
        ({"n_episodes": 2.5}, ValueError, "n_episodes"),
        ({"seed": -1}, ValueError, "seed"),
    ],
)
def test_bad_sizes_are_clear_errors(options, error, message):
    with pytest.raises(error, match=message):
        quick(**options)


def test_bad_env_and_agent_are_clear_errors():
    with pytest.raises(ValueError, match="unknown environment.*rldt_course/GridWorld-v0"):
        run_trials(QLearning, "rldt_course/Moon-v0", n_trials=1, n_episodes=1, progress=False)
    with pytest.raises(TypeError, match="agent class"):
        run_trials("RL-DT", GRID, n_trials=1, n_episodes=1, progress=False)


def test_load_results_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no results"):
        load_results(tmp_path / "nothing.csv")
    with pytest.raises(FileNotFoundError, match="no trial files"):
        load_results(tmp_path)
    bad = tmp_path / "bad.csv"
    pd.DataFrame({"algorithm": ["RL-DT"], "reward": [1.0]}).to_csv(bad, index=False)
    with pytest.raises(ValueError, match="exactly"):
        load_results(bad)
