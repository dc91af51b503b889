"""Plotting helpers shared by the course notebooks: gridworld heat maps, and sliders that step through learning.

Everything that computes something lives in ``rldt_course``; this file only draws:

- the Fig. 2 gridworld's per-state numbers (values, visits, how well a model predicts) as heat
  maps with its walls, start and goal, and arrows for a policy (``plot_grid``);
- a recorded trial (``rldt_course.learning_history``) one episode at a time: RL-DT's Fig. 2 tree
  beside its path, modes and visits on the gridworld (``draw_gridworld_learning``, notebooks 2
  and 5), and on the penalty kick its predicted chance of a goal per leg position, the kicks it
  tried and its mode (``draw_kick_learning``, notebook 8); ``step_through`` puts either behind
  an episode slider.
"""

from __future__ import annotations

import os

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

from rldt_course.envs.gridworld import MOVES


def grid_image(grid, per_state) -> np.ndarray:
    """A per-state array (flat index x * height + y, as ``true_model`` and the agents number states)
    as an image indexed [y, x], for ``imshow(..., origin="lower")``."""
    per_state = np.asarray(per_state, dtype=float)
    if per_state.shape != (grid.width * grid.height,):
        raise ValueError(
            f"expected one number per state ({grid.width * grid.height}), got an array of shape {per_state.shape}"
        )
    return per_state.reshape(grid.width, grid.height).T


def plot_grid(grid, per_state, *, policy=None, ax=None, title=None, cmap="viridis", label=None,
              number_format="{:.1f}", vmin=None, vmax=None, show_goal=True):
    """Draw one number per gridworld cell as a heat map, with the walls, the goal and the start.

    Parameters
    ----------
    grid : GridWorldEnv
        The (unwrapped) gridworld, for its size, walls, start and goal.
    per_state : array of shape (width * height,)
        The numbers to show (a value function, visit counts, an accuracy), flat state index x * height + y.
    policy : array of shape (width * height,), optional
        An action per state, drawn as arrows (not in the goal, which is never acted from).
    ax : matplotlib Axes, optional
        Where to draw (a new figure by default).
    title, label : str, optional
        The axes' title and the colour bar's label.
    number_format : str or None
        How to print each cell's number on it (None: no numbers).
    vmin, vmax : float, optional
        Colour scale limits.
    show_goal : bool
        Mark the goal cell with "G" and the start with "S".  The goal's own number is left out
        (painted pale green): the episode ends on arrival, so nothing is ever done from there.

    Returns
    -------
    matplotlib.axes.Axes
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(4.2, 3.6), constrained_layout=True)
    image = grid_image(grid, per_state)
    if show_goal:
        image[grid.goal[1], grid.goal[0]] = np.nan
    colormap = plt.get_cmap(cmap).copy()
    colormap.set_bad("#d8efd0")
    shown = ax.imshow(image, origin="lower", cmap=colormap, vmin=vmin, vmax=vmax)
    colorbar = ax.figure.colorbar(shown, ax=ax, fraction=0.046, pad=0.04)
    if label:
        colorbar.set_label(label)
    for x in range(grid.width):
        for y in range(grid.height):
            value = image[y, x]
            if number_format is not None and np.isfinite(value):
                red, green, blue, _ = shown.cmap(shown.norm(value))
                dark = 0.299 * red + 0.587 * green + 0.114 * blue < 0.55  # the cell's luminance
                ax.text(x, y - 0.28, number_format.format(value), ha="center", va="center", fontsize=7,
                        color="white" if dark else "black")
    if policy is not None:
        policy = np.asarray(policy).reshape(grid.width, grid.height)
        for x in range(grid.width):
            for y in range(grid.height):
                if (x, y) == tuple(grid.goal):
                    continue
                dx, dy = MOVES[int(policy[x, y])]
                ax.annotate("", xy=(x + 0.3 * dx, y + 0.08 + 0.3 * dy), xytext=(x - 0.3 * dx, y + 0.08 - 0.3 * dy),
                            arrowprops=dict(arrowstyle="->", color="white", lw=1.6))
    for x, y in grid.east_walls:  # a wall on the east side of cell (x, y)
        ax.plot([x + 0.5, x + 0.5], [y - 0.5, y + 0.5], color="black", linewidth=4)
    for x, y in grid.north_walls:
        ax.plot([x - 0.5, x + 0.5], [y + 0.5, y + 0.5], color="black", linewidth=4)
    if show_goal:
        for (x, y), letter in ((grid.goal, "G"), (grid.start, "S")):
            ax.text(x - 0.38, y + 0.38, letter, ha="left", va="top", fontsize=9, fontweight="bold", color="#ff5050")
    ax.set_xticks(range(grid.width))
    ax.set_yticks(range(grid.height))
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    if title:
        ax.set_title(title, fontsize=10)
    return ax


# ------------------------------------------------------------------------------------------------
# Your exercises in the notebooks
# ------------------------------------------------------------------------------------------------
def your_exercise(name: str):
    """Your copy of exercise module ``name``, imported afresh so your latest edits show up without a restart.

    It comes from ``exercises/``, or from the folder the ``RLDT_IMPL`` environment variable names
    (``RLDT_IMPL=solutions jupyter lab`` runs the cells with the course's own answers, which must
    reproduce the reference's numbers exactly).  The other exercises it imports (ex03 uses your
    ex02) are imported afresh too.
    """
    from rldt_course.grading import IMPL_ENV_VAR, load_exercise

    return load_exercise(name, impl=os.environ.get(IMPL_ENV_VAR) or "exercises", reload=True)


def your_rldt():
    """RL-DT with your CHECK-POLICY (ex07's ``StudentRLDT``) once ex07 is written, else the reference ``RLDT``.

    Returns
    -------
    (type, bool)
        The agent class, and whether it runs your ex07 functions.
    """
    from rldt_course.agents import RLDT

    ex07 = your_exercise("ex07_rldt_exploration")
    one_state = np.zeros((1, 1))  # the smallest model: one state, one action
    try:
        ex07.reachable_states(one_state, 0, 1)
        ex07.check_policy(one_state, np.array([0]), 1.0)
        ex07.exploration_bonus(np.zeros((1, 1), dtype=int), np.array([0]))
    except NotImplementedError as hint:
        print("ex07 is not written yet, so RL-DT decides its mode with the reference CHECK-POLICY:", hint)
        return RLDT, False
    return ex07.StudentRLDT, True


# ------------------------------------------------------------------------------------------------
# Stepping through learning: pictures of a recorded trial (rldt_course.learning_history) and the
# slider that redraws them.  The drawings read the history only; moving the slider never learns.
# ------------------------------------------------------------------------------------------------
MODE_COLOURS = {"exploration": "#e68310", "exploitation": "#1f4e9c", None: "0.5"}  # as notebook 5's mode strip
OUTCOME_COLOURS = {"goal": "#2e8b3a", "miss": "#c0392b", "fall": "0.3"}


def describe_modes(modes) -> str:
    """The modes of an episode's steps in words, e.g. "exploration (steps 1-12), then exploitation (13-20)"."""
    runs = []  # [mode, first step, last step]
    for number, mode in enumerate(modes, start=1):
        if runs and runs[-1][0] == mode:
            runs[-1][2] = number
        else:
            runs.append([mode, number, number])
    if len(runs) == 1:
        return f"{runs[0][0] or 'no mode'} at every step"
    parts = [f"{mode or 'no mode'} ({first}-{last})" if first != last else f"{mode or 'no mode'} ({first})"
             for mode, first, last in runs]
    return "steps " + ", then ".join(parts)


def draw_gridworld_learning(history, episode, grid, *, figsize=(14.5, 4.8)):
    """RL-DT on the gridworld after ``episode`` episodes: its Fig. 2 tree beside its path, modes and visits.

    Parameters
    ----------
    history : rldt_course.learning_history.LearningHistory
        A gridworld trial recorded with ``snapshot=tree_snapshot(0)`` (the tree for the change in x).
    episode : int
        Which episode (1 .. len(history)).
    grid : GridWorldEnv
        The (unwrapped) gridworld.

    Returns
    -------
    matplotlib.figure.Figure
        Left: the tree as RL-DT had learned it at the end of the episode.  Right: the visits of
        every cell so far (grey scale, fixed over the whole trial) and the episode's path, each
        move coloured by the agent's mode when it chose it (orange exploration, blue
        exploitation).
    """
    from rldt_course.envs.gridworld import ACTION_NAMES

    record = history.episode(episode)
    figure = plt.figure(figsize=figsize, constrained_layout=True)
    tree_axes, grid_axes = figure.subplots(1, 2, gridspec_kw={"width_ratios": [2.1, 1]})
    tree = record.snapshot
    if tree is None or tree.root_ is None:
        tree_axes.text(0.5, 0.5, "no experience yet", ha="center", va="center")
        tree_axes.set_axis_off()
    else:
        tree.plot(ax=tree_axes, feature_names=["action", "x", "y"], value_names={0: ACTION_NAMES},
                  outcome_format="{:+d}")
    tree_axes.set_title(f"RL-DT's tree for the change in x after episode {record.episode} "
                        f"({tree.n_experiences_ if tree is not None else 0} experiences)", fontsize=10)
    most = max(int(r.visits.sum(axis=1).max()) for r in history.episodes)
    plot_grid(grid, record.visits.sum(axis=1), ax=grid_axes, cmap="Greys", number_format="{:.0f}", vmin=0,
              vmax=max(most, 1), label="visits so far")
    path = np.array(record.path, dtype=float)
    for k, step in enumerate(record.steps):
        (x0, y0), (x1, y1) = path[k], path[k + 1]
        colour = MODE_COLOURS.get(step.mode, "0.5")
        if (x0, y0) == (x1, y1):  # a move into a wall or the border: a dot where it bumped
            grid_axes.plot(x0, y0 + 0.15, "o", color=colour, markersize=4, zorder=4)
        else:
            grid_axes.annotate("", xy=(x1, y1 + 0.15), xytext=(x0, y0 + 0.15), zorder=4,
                               arrowprops=dict(arrowstyle="->", color=colour, lw=2.0, shrinkA=2, shrinkB=2))
    handles = [plt.Line2D([], [], color=c, lw=2, label=m) for m, c in MODE_COLOURS.items() if m in record.modes]
    grid_axes.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, fontsize=8,
                     frameon=False)
    grid_axes.set_title(f"episode {record.episode} of {len(history)}: {record.row['steps']} steps, "
                        f"return {record.row['reward']:+g}\n{describe_modes(record.modes)}", fontsize=9)
    return figure


def draw_kick_learning(history, episode, table, ball_offset_mm, *, figsize=(11, 6.4)):
    """RL-DT on the penalty kick after ``episode`` episodes: what its model predicts, what it tried, its mode.

    Parameters
    ----------
    history : rldt_course.learning_history.LearningHistory
        A kick-table trial recorded with ``snapshot=KickBelief(table, ball_offset_mm)``.
    episode : int
        Which episode (1 .. len(history)).
    table : rldt_course.envs.kick_table.KickTable
        The kick table of the trial (``env.unwrapped.table``).
    ball_offset_mm : float
        The ball's offset in the trial.

    Returns
    -------
    matplotlib.figure.Figure
        Top: the model's predicted chance of a goal per leg position at the end of the episode
        (bars) and the table's measured goal rate (dots).  Middle: the kicks tried from each leg
        position so far, and the goals among them.  Bottom: this episode's leg positions step by
        step, coloured by the agent's mode, ending in the kick (or the fall).
    """
    from rldt_course.analysis import kick_outcomes
    from rldt_course.learning_history import kicks_tried, leg_path_mm

    record = history.episode(episode)
    legs = np.asarray(table.foot_shifts_mm, dtype=float)
    width = 0.8 * float(np.min(np.diff(legs))) if len(legs) > 1 else 3.0
    figure = plt.figure(figsize=figsize, constrained_layout=True)
    belief_axes, tried_axes, path_axes = figure.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [3, 2, 2]})
    predicted = np.asarray(record.snapshot, dtype=float)
    belief_axes.bar(legs, np.nan_to_num(predicted), width=width, color="#4a78a8",
                    label="the model's predicted chance of a goal")
    belief_axes.plot(legs, kick_outcomes(table, ball_offset_mm)["goal"], "o", color="black", markersize=4,
                     label="the kick table's measured goal rate")
    belief_axes.set_ylim(0, 1.12)
    belief_axes.set_ylabel("P(goal) kicking\nfrom there")
    belief_axes.legend(loc="upper right", fontsize=8)
    mode = record.modes[-1] if record.modes else None
    belief_axes.text(0.01, 0.95, f"mode at the end of the episode: {mode}", transform=belief_axes.transAxes,
                     va="top", fontsize=10, color="white",
                     bbox=dict(boxstyle="round,pad=0.3", facecolor=MODE_COLOURS.get(mode, "0.5"), edgecolor="none"))
    belief_axes.set_title(f"episode {record.episode} of {len(history)}: {record.row['outcome']}, "
                          f"reward {record.row['reward']:+g} ({describe_modes(record.modes)})", fontsize=10)

    tried = kicks_tried(history, record.episode, legs)
    tried_axes.bar(legs, tried["kicks"], width=width, color="0.75", label="kicks so far")
    tried_axes.bar(legs, tried["goals"], width=width, color=OUTCOME_COLOURS["goal"], label="goals among them")
    tried_axes.set_ylabel("kicks tried")
    tried_axes.yaxis.set_major_locator(MaxNLocator(integer=True))
    tried_axes.set_ylim(0, max(1, int(tried["kicks"].max())) * 1.15)
    tried_axes.legend(loc="upper right", fontsize=8)

    path = leg_path_mm(record)
    steps = np.arange(len(path))
    path_axes.plot(path, steps, color="0.6", linewidth=1, zorder=1)
    colours = [MODE_COLOURS.get(m, "0.5") for m in record.modes]
    path_axes.scatter(path[:-1], steps[:-1], c=colours, s=30, zorder=2)
    path_axes.scatter(path[-1:], steps[-1:], marker="*", s=180, zorder=3,
                      color=OUTCOME_COLOURS.get(record.row["outcome"], "0.5"), label=f"the end: {record.row['outcome']}")
    handles = [plt.Line2D([], [], marker="o", linestyle="", color=c, label=m)
               for m, c in MODE_COLOURS.items() if m in record.modes]
    path_axes.legend(handles=handles + [path_axes.collections[-1]], loc="upper right", fontsize=8)
    path_axes.set_ylim(max(len(path) - 1, 1) + 0.6, -0.6)  # step 0 (the start) at the top
    path_axes.set_ylabel("step of this\nepisode")
    path_axes.yaxis.set_major_locator(MaxNLocator(integer=True))
    path_axes.set_xlabel("leg position: foot shift from the hip (mm)")
    path_axes.set_xlim(legs[0] - width, legs[-1] + width)
    return figure


def step_through(history, draw, *, static=None, episode=None, **draw_options):
    """A slider over the episodes of a recorded trial that redraws ``draw(history, episode, **draw_options)``.

    Parameters
    ----------
    history : rldt_course.learning_history.LearningHistory
    draw : callable
        ``draw_gridworld_learning`` or ``draw_kick_learning`` (anything returning a Figure).
    static : bool, optional
        Draw one frame instead of a slider (default: in fast mode, ``RLDT_FAST=1``, as CI runs
        the notebooks headless; also when ipywidgets is missing).
    episode : int, optional
        The episode shown first (default: the last).

    Returns
    -------
    ipywidgets.VBox or None
        The slider above its picture (shown when it is the cell's last expression); None when
        the frame was drawn statically.
    """
    from IPython.display import display

    episode = len(history) if episode is None else int(episode)
    history.episode(episode)  # a clear error for an episode outside the trial
    if static is None:
        static = os.environ.get("RLDT_FAST") == "1"
    widgets = None
    if not static:
        try:
            import ipywidgets as widgets
        except ImportError:
            print("ipywidgets is not installed: one frame instead of the slider (pip install ipywidgets)")
    if widgets is None:
        figure = draw(history, episode, **draw_options)
        display(figure)
        plt.close(figure)
        return None
    slider = widgets.IntSlider(value=episode, min=1, max=len(history), step=1, description="episode",
                               continuous_update=False, layout=widgets.Layout(width="60%"))
    picture = widgets.Output()

    def redraw(change=None):
        with picture:
            picture.clear_output(wait=True)
            figure = draw(history, slider.value, **draw_options)
            display(figure)
            plt.close(figure)

    slider.observe(redraw, names="value")
    redraw()
    return widgets.VBox([slider, picture])
