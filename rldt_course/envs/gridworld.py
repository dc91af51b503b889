"""The gridworld of the paper's Fig. 2: a small grid with a wall, where a tree learns the change in x.

The state is <x, y> (x grows to the right, y grows upward), a ``MultiDiscrete([width, height])``.
The four actions move one cell; a move into the border or a wall leaves the agent where it is.
Each move costs -1; the move that reaches the goal earns ``goal_reward`` instead and ends the
episode.

With the default layout (5 x 5, one wall with a door between columns 2 and 3, start at the
bottom right, goal at the top left) the decision tree that predicts the change in x has the
structure section IV describes: its first split is on the action LEFT; when the action is
neither LEFT nor RIGHT it predicts no change; and where the wall or the border blocks a move
it has splits on x and y specific to those cells (LEFT from x = 3 changes x only when y = 2, through the door).
Why LEFT first: the goal lies on the left border, so the agent's experience (which never acts
from the goal) holds more unblocked LEFT moves than RIGHT ones, and isolating LEFT gains more.

The actions are numbered clockwise from LEFT (0 LEFT, 1 UP, 2 RIGHT, 3 DOWN), so that no
numeric split ``a > v`` can put LEFT and RIGHT together apart from UP and DOWN.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rldt_course.spaces import check_action

LEFT, UP, RIGHT, DOWN = 0, 1, 2, 3
ACTION_NAMES = ("LEFT", "UP", "RIGHT", "DOWN")
MOVES = {LEFT: (-1, 0), UP: (0, 1), RIGHT: (1, 0), DOWN: (0, -1)}

# A wall on the east side of these cells: between columns 2 and 3, with a door at y = 2.
DEFAULT_EAST_WALLS = ((2, 0), (2, 1), (2, 3), (2, 4))


def _is_whole(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _check_layout(width, height, start, goal, east_walls, north_walls, step_reward, goal_reward, max_steps) -> None:
    """A ValueError that says what to change if the grid's arguments cannot make an MDP."""
    if not (_is_whole(width) and _is_whole(height)) or width < 2 or height < 1:
        raise ValueError(f"a {width!r} x {height!r} grid is not possible: use whole numbers, width >= 2 and height >= 1")

    def on_grid(cell) -> bool:
        return (len(tuple(cell)) == 2 and all(_is_whole(v) for v in cell)
                and 0 <= cell[0] < width and 0 <= cell[1] < height)

    for name, cell in (("start", start), ("goal", goal)):
        if not on_grid(cell):
            raise ValueError(f"{name} {cell!r} is outside the {width} x {height} grid: use a cell (x, y) with "
                             f"0 <= x < {width} and 0 <= y < {height}")
    if tuple(start) == tuple(goal):
        raise ValueError(f"the goal {tuple(goal)} is the start: an episode would have no step to learn from; "
                         "put the goal somewhere else")
    for name, walls in (("east_walls", east_walls), ("north_walls", north_walls)):
        off = [tuple(cell) for cell in walls if not on_grid(cell)]
        if off:
            raise ValueError(f"{name} {off} lie outside the {width} x {height} grid: a wall belongs to a cell (x, y) "
                             "of the grid (it blocks that cell's east or north side)")
    for name, value in (("step_reward", step_reward), ("goal_reward", goal_reward)):
        if not isinstance(value, (int, float, np.number)) or isinstance(value, bool) or not np.isfinite(value):
            raise ValueError(f"{name}={value!r} must be a finite number")
    if not _is_whole(max_steps) or max_steps < 1:
        raise ValueError(f"max_steps={max_steps!r} must be a positive whole number of steps per episode")


class GridWorldEnv(gym.Env):
    """The Fig. 2 gridworld: reach the goal cell; walls block some moves.

    Parameters
    ----------
    width, height : int
        Size of the grid.
    start, goal : tuple of int
        Start and goal cells (x, y).
    east_walls : iterable of (x, y)
        Cells with a wall on their east side (blocking RIGHT from the cell and LEFT into it).
    north_walls : iterable of (x, y)
        Cells with a wall on their north side (blocking UP from the cell and DOWN into it).
    step_reward, goal_reward : float
        Reward of a move, and of the move that reaches the goal.
    max_steps : int
        Episodes are truncated after this many steps.
    render_mode : {None, "rgb_array"}
        ``"rgb_array"`` makes ``render()`` return an (H, W, 3) uint8 picture of the grid.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        width: int = 5,
        height: int = 5,
        start: tuple[int, int] = (4, 0),
        goal: tuple[int, int] = (0, 4),
        east_walls=DEFAULT_EAST_WALLS,
        north_walls=(),
        step_reward: float = -1.0,
        goal_reward: float = 10.0,
        max_steps: int = 100,
        render_mode: str | None = None,
    ):
        _check_layout(width, height, start, goal, east_walls, north_walls, step_reward, goal_reward, max_steps)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r} is not supported: use None or 'rgb_array'")
        self.width, self.height = width, height
        self.start, self.goal = tuple(start), tuple(goal)
        self.east_walls = frozenset(map(tuple, east_walls))
        self.north_walls = frozenset(map(tuple, north_walls))
        self.step_reward, self.goal_reward = float(step_reward), float(goal_reward)
        self.max_steps = max_steps
        self.render_mode = render_mode
        self.max_reward = max(self.step_reward, self.goal_reward)  # the maximum one-step reward (Rmax)
        self.observation_space = spaces.MultiDiscrete([width, height])
        self.action_space = spaces.Discrete(4)
        self._position = self.start
        self._steps = 0

    # --- the MDP -------------------------------------------------------------------------------------

    def blocked(self, x: int, y: int, action: int) -> bool:
        """True if a wall or the border stops ``action`` from cell (x, y)."""
        dx, dy = MOVES[action]
        nx, ny = x + dx, y + dy
        if not (0 <= nx < self.width and 0 <= ny < self.height):
            return True
        if dx == 1:
            return (x, y) in self.east_walls
        if dx == -1:
            return (nx, ny) in self.east_walls
        if dy == 1:
            return (x, y) in self.north_walls
        return (nx, ny) in self.north_walls

    def transition(self, x: int, y: int, action: int) -> tuple[int, int]:
        """The cell that ``action`` leads to from (x, y)."""
        if self.blocked(x, y, action):
            return x, y
        dx, dy = MOVES[action]
        return x + dx, y + dy

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._position = self.start
        self._steps = 0
        return self._observation(), {}

    def step(self, action):
        action = check_action(action, 4)
        self._position = self.transition(*self._position, action)
        self._steps += 1
        terminated = self._position == self.goal
        reward = self.goal_reward if terminated else self.step_reward
        truncated = not terminated and self._steps >= self.max_steps
        return self._observation(), reward, terminated, truncated, {}

    def _observation(self) -> np.ndarray:
        return np.array(self._position, dtype=np.int64)

    def optimal_return(self) -> float:
        """The undiscounted return of a shortest path from start to goal (breadth-first search)."""
        distance = {self.start: 0}
        frontier = [self.start]
        while frontier and self.goal not in distance:
            next_frontier = []
            for cell in frontier:
                for action in MOVES:
                    neighbour = self.transition(*cell, action)
                    if neighbour not in distance:
                        distance[neighbour] = distance[cell] + 1
                        next_frontier.append(neighbour)
            frontier = next_frontier
        if self.goal not in distance:
            raise ValueError(f"the goal {self.goal} cannot be reached from {self.start}: check the walls")
        moves = distance[self.goal]
        return self.goal_reward + (moves - 1) * self.step_reward

    def true_model(self):
        """The exact MDP as dense arrays (P (S, A, S) over continuing moves, R (S, A)), states indexed x * height + y."""
        n_states = self.width * self.height
        transitions = np.zeros((n_states, 4, n_states))
        rewards = np.zeros((n_states, 4))
        for x in range(self.width):
            for y in range(self.height):
                state = x * self.height + y
                for action in MOVES:
                    nx, ny = self.transition(x, y, action)
                    if (x, y) == self.goal:  # the goal is never acted from; make it absorbing and free
                        transitions[state, action, state] = 0.0
                        continue
                    if (nx, ny) == self.goal:
                        rewards[state, action] = self.goal_reward
                    else:
                        rewards[state, action] = self.step_reward
                        transitions[state, action, nx * self.height + ny] = 1.0
        return transitions, rewards

    # --- pictures --------------------------------------------------------------------------------------

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self.draw()

    def draw(self, cell: int = 48) -> np.ndarray:
        """The grid as an (H, W, 3) uint8 image: walls black, goal green, agent red."""
        height_px, width_px = self.height * cell + 1, self.width * cell + 1
        image = np.full((height_px, width_px, 3), 255, dtype=np.uint8)

        def box(x: int, y: int):  # pixel slices of cell (x, y); y grows upward, image rows downward
            top = (self.height - 1 - y) * cell
            return slice(top, top + cell + 1), slice(x * cell, x * cell + cell + 1)

        rows, cols = box(*self.goal)
        image[rows, cols] = (120, 200, 120)
        image[::cell, :] = (180, 180, 180)
        image[:, ::cell] = (180, 180, 180)
        for x, y in self.east_walls:
            rows, cols = box(x, y)
            image[rows, max(cols.stop - 3, 0):cols.stop + 2] = 0
        for x, y in self.north_walls:
            rows, cols = box(x, y)
            image[max(rows.start - 2, 0):rows.start + 3, cols] = 0
        image[:3, :] = image[-3:, :] = 0
        image[:, :3] = image[:, -3:] = 0
        rows, cols = box(*self._position)
        yy, xx = np.mgrid[rows, cols]
        centre_r, centre_c = (rows.start + rows.stop) / 2, (cols.start + cols.stop) / 2
        disc = (yy - centre_r) ** 2 + (xx - centre_c) ** 2 <= (cell * 0.3) ** 2
        image[yy[disc], xx[disc]] = (220, 40, 40)
        return image
