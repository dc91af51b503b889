"""A plotting helper shared by the course notebooks: the gridworld's per-state numbers as heat maps.

Everything that computes something lives in ``rldt_course``; this file only draws the Fig. 2
gridworld's per-state numbers (values, visits, how well a model predicts) as heat maps with its
walls, start and goal, and arrows for a policy.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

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
