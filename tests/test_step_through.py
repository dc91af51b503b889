"""The pictures behind the notebooks' episode sliders (notebooks/course.py), checked without a browser:
what each frame shows, and that moving the slider redraws from the recorded history without learning again."""

from __future__ import annotations


import gymnasium as gym
import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from rldt_course.agents import RLDT  # noqa: E402
from rldt_course.analysis import kick_outcomes  # noqa: E402
from rldt_course.learning_history import (  # noqa: E402
    KickBelief, kicks_tried, leg_path_mm, record_learning, record_trial, tree_snapshot,
)


@pytest.fixture(scope="module")
def grid_history():
    env = gym.make("rldt_course/GridWorld-v0")
    agent = RLDT(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward, seed=0)
    return env.unwrapped, record_learning(agent, env, 6, seed=0, reseed_each_episode=True, snapshot=tree_snapshot(0))


@pytest.fixture(scope="module")
def kick_history():
    kwargs = {"ball_offset_mm": 30.0, "table": "fixed_ball"}
    table = gym.make("rldt_course/PenaltyKickTable-v0", **kwargs).unwrapped.table
    history = record_trial(RLDT, "rldt_course/PenaltyKickTable-v0", n_episodes=20, trial=1, env_kwargs=kwargs,
                           snapshot=KickBelief(table, 30.0))
    return table, history


def texts(ax):
    return [t.get_text() for t in ax.texts]


def test_describe_modes(course):
    assert course.describe_modes(["exploration"] * 3) == "exploration at every step"
    assert (course.describe_modes(["exploration", "exploration", "exploitation"])
            == "steps exploration (1-2), then exploitation (3)")


@pytest.mark.parametrize("episode", [1, 6])
def test_gridworld_frame_shows_the_tree_the_visits_the_path_and_the_modes(course, grid_history, episode):
    grid, history = grid_history
    record = history.episode(episode)
    figure = course.draw_gridworld_learning(history, episode, grid)
    tree_axes, grid_axes = figure.axes[:2]
    # The tree: the snapshot's root test (Fig. 2: the action LEFT) and leaves holding all its experiences.
    labels = texts(tree_axes)
    assert "action = LEFT" in labels
    leaf_total = sum(int(t.split("n=")[1]) for t in labels if "n=" in t)
    assert leaf_total == record.snapshot.n_experiences_ == sum(r.row["steps"] for r in history.episodes[:episode])
    assert f"after episode {episode}" in tree_axes.get_title()
    # The heat map is the visits so far, cell by cell, on one colour scale for the whole trial.
    image = grid_axes.images[0]
    shown = np.ma.filled(image.get_array(), np.nan)
    expected = record.visits.sum(axis=1).reshape(grid.width, grid.height).T.astype(float)
    expected[grid.goal[1], grid.goal[0]] = np.nan
    np.testing.assert_array_equal(shown, expected)
    assert image.get_clim()[1] == max(r.visits.sum(axis=1).max() for r in history.episodes)
    # The path: one arrow per move (a dot per bump into a wall), coloured by the mode it was chosen in.
    arrows = [a for a in grid_axes.texts if getattr(a, "arrow_patch", None) is not None and a.get_text() == ""]
    bumps = [line for line in grid_axes.lines if line.get_marker() == "o"]
    path = record.path
    moves = sum(1 for here, there in zip(path, path[1:]) if here != there)
    assert len(arrows) == moves and len(bumps) == len(path) - 1 - moves
    colours = {matplotlib.colors.to_hex(a.arrow_patch.get_edgecolor()) for a in arrows}
    assert colours == {course.MODE_COLOURS[m] for m, (here, there) in zip(record.modes, zip(path, path[1:]))
                       if here != there}
    assert f"episode {episode} of {len(history)}" in grid_axes.get_title()
    assert course.describe_modes(record.modes) in grid_axes.get_title()
    plt.close(figure)


def test_gridworld_frames_differ_between_a_first_and_a_later_episode(course, grid_history):
    grid, history = grid_history
    first = history.episode(1)
    last = history.episode(len(history))
    assert first.modes[0] == "exploration" and last.modes[-1] == "exploitation"
    assert len(first.steps) > len(last.steps)  # it explores first, then walks the short path


@pytest.mark.parametrize("episode", [1, 20])
def test_kick_frame_shows_the_predictions_the_kicks_tried_the_path_and_the_mode(course, kick_history, episode):
    table, history = kick_history
    record = history.episode(episode)
    figure = course.draw_kick_learning(history, episode, table, 30.0)
    belief_axes, tried_axes, path_axes = figure.axes[:3]
    legs = table.foot_shifts_mm
    # Top: one bar per leg position, the model's predicted chance of a goal; dots, the table's measured rate.
    heights = [bar.get_height() for bar in belief_axes.patches]
    np.testing.assert_allclose(heights, np.nan_to_num(record.snapshot))
    np.testing.assert_allclose([bar.get_x() + bar.get_width() / 2 for bar in belief_axes.patches], legs)
    np.testing.assert_allclose(belief_axes.lines[0].get_ydata(), kick_outcomes(table, 30.0)["goal"])
    mode = record.modes[-1]
    assert f"mode at the end of the episode: {mode}" in texts(belief_axes)
    assert f"episode {episode} of {len(history)}: {record.row['outcome']}" in belief_axes.get_title()
    # Middle: the kicks and goals so far, per leg position.
    tried = kicks_tried(history, episode, legs)
    bars = [bar.get_height() for bar in tried_axes.patches]
    np.testing.assert_array_equal(bars[:len(legs)], tried["kicks"])
    np.testing.assert_array_equal(bars[len(legs):], tried["goals"])
    # Bottom: this episode's leg positions, step by step, each coloured by the mode of its act.
    steps, end = path_axes.collections[:2]
    np.testing.assert_allclose(steps.get_offsets()[:, 0], leg_path_mm(record)[:-1])
    np.testing.assert_allclose(end.get_offsets()[0], (leg_path_mm(record)[-1], len(record.steps)))
    colours = [matplotlib.colors.to_hex(c) for c in steps.get_facecolors()]
    assert colours == [course.MODE_COLOURS[m] for m in record.modes]
    plt.close(figure)


def test_kick_frames_show_the_model_learning(kick_history):
    _, history = kick_history
    assert np.nanmax(history.episode(1).snapshot) < np.nanmax(history.episode(20).snapshot)


def test_static_step_through_draws_one_frame_and_closes_it(course, grid_history, capsys):
    grid, history = grid_history
    drawn = []

    def draw(h, episode, **options):
        drawn.append(episode)
        return course.draw_gridworld_learning(h, episode, **options)

    before = plt.get_fignums()
    assert course.step_through(history, draw, static=True, grid=grid) is None
    assert drawn == [len(history)]
    assert plt.get_fignums() == before
    with pytest.raises(ValueError, match="not in this history"):
        course.step_through(history, draw, static=True, episode=0, grid=grid)


def test_the_slider_redraws_from_the_history_without_learning_again(course, grid_history, monkeypatch):
    pytest.importorskip("ipywidgets")
    grid, history = grid_history
    agent = history.agent
    experiences = agent.model_.n_experiences_
    drawn = []

    def draw(h, episode):
        drawn.append(episode)
        figure, ax = plt.subplots()
        ax.set_title(str(episode))
        return figure

    monkeypatch.delenv("RLDT_FAST", raising=False)
    box = course.step_through(history, draw, episode=2)
    slider = box.children[0]
    assert (slider.min, slider.max, slider.value) == (1, len(history), 2)
    slider.value = 5
    slider.value = 1
    assert drawn == [2, 5, 1]
    assert agent.model_.n_experiences_ == experiences  # nothing was learned while sliding
    monkeypatch.setenv("RLDT_FAST", "1")  # fast mode (CI): one static frame
    assert course.step_through(history, draw) is None
    assert drawn[-1] == len(history)
