"""The penalty kick sampled from a table of physics-calibrated kick outcomes: the same MDP, microseconds a step.

The paper's experiments need 30 trials x 1500 episodes per algorithm; the PyBullet penalty kick
runs a few episodes a second.  ``python -m rldt_course calibrate`` (``rldt_course.calibration``)
therefore kicks the PyBullet Nao many times at every ball offset and leg position and records
what happened; this environment replays those frequencies:

* **Ball feature.**  Each (offset, leg position) cell holds the distribution of the ball's image
  bin the head camera gave there.  An episode draws one quantile ``u`` and reads every step's
  ball bin at quantile ``u`` of the current cell, so (as in the simulator, where the ball lies
  still until the kick) the feature stays consistent within an episode and changes with the leg
  only as much as the camera's view changed.
* **MOVE.**  Arriving at a leg position, the robot falls with the frequency the physics robot
  fell on arriving there (pooled over ball offsets, which do not change how the robot stands);
  positions the physics robot never reached upright are falls.  The table's leg positions are
  the bins of the foot-shift feature (the commanded shift), which spans the foot's workspace: a
  MOVE past either end is a fall, as in the physics env.
* **KICK.**  Goal, miss or fall with the cell's frequencies.
* **Offsets between grid points** (the random-ball experiment draws them from a continuum) use
  one of the two neighbouring grid offsets, chosen with probability proportional to closeness.

Spaces, rewards, terminal observations, ``reset`` options and ``info`` keys are those of
``NaoPenaltyKickEnv``.  Each step uses pure Python numbers and precomputed lists; random numbers
come from ``self.np_random`` in blocks.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rldt_course.envs.penalty_kick import (
    BALL_BIN_PIXELS, DEFAULT_MAX_STEPS, FALL_REWARD, GOAL_REWARD, KICK, MISS_REWARD, MOVE_OUT, MOVE_REWARD,
    SCOREABLE_RATE, check_ball_offset, draw_ball_offset, n_leg_bins,
)
from rldt_course.nao.interface import FALL, GOAL, MISS
from rldt_course.spaces import check_action

DATA_DIR = Path(__file__).resolve().parents[1] / "data"
DEFAULT_TABLE = DATA_DIR / "kick_table.npz"
# Section VI's first experiment: "every episode began with this exact setup".  The ball lies exactly
# 30 mm left of the mark (no placement noise), kicked 40 times from every leg position:
# `python -m rldt_course calibrate --offsets 30 --kicks 40 --ball-jitter 0 --out <this file>`.
FIXED_BALL_TABLE = DATA_DIR / "kick_table_fixed_ball.npz"
# Names ``load_kick_table`` (and the env's ``table=``) accept for the shipped tables.
SHIPPED_TABLES = {"default": DEFAULT_TABLE, "fixed_ball": FIXED_BALL_TABLE}
QUANTILE_LEVELS = 256  # resolution of the per-episode ball-bin quantile
_COUNT_FIELDS = ("kicks", "goals", "misses", "kick_falls", "arrivals", "move_falls", "ball_bins")


@dataclass
class KickTable:
    """Kick outcomes of the physics penalty kick per (ball offset, leg position) cell.

    Attributes
    ----------
    offsets_mm : (n_offsets,) float
        Calibrated ball offsets, increasing.
    foot_shifts_mm : (n_legs,) float
        Leg positions: the commanded foot shift (mm from the stance hip) of each bin of the leg
        feature, the foot's workspace.
    leg_bins : (n_legs,) int
        The leg feature the physics env reported at each position.
    start_index : int
        The leg position an episode starts at.
    kicks, goals, misses, kick_falls : (n_offsets, n_legs) int
        Kicks taken from each cell and how they ended.
    arrivals, move_falls : (n_offsets, n_legs) int
        MOVEs that arrived at each leg position, and how many of them ended in a fall.
    ball_bins : (n_offsets, n_legs, n_ball_bins + 1) int
        How often each ball bin (last: no ball in view) was observed in each cell.
    metadata : dict
        Seed, kicks per cell, versions, date, run time (kick_table.json).
    """

    offsets_mm: np.ndarray
    foot_shifts_mm: np.ndarray
    leg_bins: np.ndarray
    start_index: int
    kicks: np.ndarray
    goals: np.ndarray
    misses: np.ndarray
    kick_falls: np.ndarray
    arrivals: np.ndarray
    move_falls: np.ndarray
    ball_bins: np.ndarray
    metadata: dict = field(default_factory=dict)

    @property
    def n_ball_bins(self) -> int:
        return int(self.ball_bins.shape[2]) - 1

    def goal_rate(self) -> np.ndarray:
        """Goals per kick of each cell (NaN where no kick was taken)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.kicks > 0, self.goals / np.maximum(self.kicks, 1), np.nan)

    def offset_index(self, ball_offset_mm: float) -> int:
        """Index of a calibrated offset (a ValueError naming the grid if it is not one)."""
        matches = np.nonzero(np.isclose(self.offsets_mm, ball_offset_mm, atol=1e-6))[0]
        if len(matches) == 0:
            raise ValueError(f"{ball_offset_mm} mm is not a calibrated offset; the grid is {self.offsets_mm.tolist()}")
        return int(matches[0])

    def scoreable_ranges(self, rate: float = SCOREABLE_RATE) -> list[tuple[float, float]]:
        """Runs of calibrated offsets from which some leg position scores at least ``rate`` of its kicks."""
        best = np.nan_to_num(self.goal_rate(), nan=0.0).max(axis=1)
        ranges, start = [], None
        for k, ok in enumerate(best >= rate):
            if ok and start is None:
                start = k
            if not ok and start is not None:
                ranges.append((float(self.offsets_mm[start]), float(self.offsets_mm[k - 1])))
                start = None
        if start is not None:
            ranges.append((float(self.offsets_mm[start]), float(self.offsets_mm[-1])))
        return ranges

    def save(self, path: str | Path = DEFAULT_TABLE) -> Path:
        """Write the counts (compressed .npz) and the metadata (.json next to it)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(
            path, offsets_mm=self.offsets_mm, foot_shifts_mm=self.foot_shifts_mm, leg_bins=self.leg_bins,
            start_index=np.int64(self.start_index), **{name: getattr(self, name) for name in _COUNT_FIELDS},
        )
        path.with_suffix(".json").write_text(json.dumps(self.metadata, indent=2, sort_keys=True) + "\n")
        return path


def kick_table_path(path: str | Path | None = None) -> Path:
    """The file of a kick table: a path, or the name of a shipped table (``"default"``, ``"fixed_ball"``)."""
    if path is None:
        return DEFAULT_TABLE
    if isinstance(path, str) and path in SHIPPED_TABLES:
        return SHIPPED_TABLES[path]
    return Path(path)


def load_kick_table(path: str | Path | None = None) -> KickTable:
    """Read a kick table written by ``python -m rldt_course calibrate``.

    ``path`` is a file, or the name of a shipped table: ``"default"`` (ball offsets 0-140 mm every 10 mm,
    the ball placed by hand with 3 mm of noise; used when ``path`` is None) or ``"fixed_ball"``
    (the ball exactly 30 mm left, 40 kicks per leg position: section VI's first experiment).
    """
    path = kick_table_path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"kick table {path} does not exist: run `python -m rldt_course calibrate --out {path}` "
            "(or pass the path of a table it wrote)"
        )
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: np.asarray(data[name]) for name in data.files}
        _check_whole_counts(arrays)
        table = KickTable(
            offsets_mm=arrays["offsets_mm"].astype(float), foot_shifts_mm=arrays["foot_shifts_mm"].astype(float),
            leg_bins=arrays["leg_bins"].astype(np.int64), start_index=int(arrays["start_index"]),
            **{name: arrays[name].astype(np.int64) for name in _COUNT_FIELDS},
        )
    except Exception as error:  # noqa: BLE001  (a damaged file fails in many ways: BadZipFile, EOFError, zlib.error...)
        raise ValueError(
            f"{path} is not a kick table ({type(error).__name__}: {error}): it may be truncated or "
            "damaged; recreate it with `python -m rldt_course calibrate --out <file>`, or pass another table"
        ) from None
    meta = path.with_suffix(".json")
    try:
        table.metadata = json.loads(meta.read_text()) if meta.is_file() else {}
    except ValueError as error:
        raise ValueError(f"{meta}, the metadata of {path.name}, is not valid JSON ({error}): recreate the table") from None
    validate_kick_table(table, path)
    n_off, n_leg = len(table.offsets_mm), len(table.foot_shifts_mm)
    for name in _COUNT_FIELDS:
        shape = getattr(table, name).shape
        if shape[:2] != (n_off, n_leg):
            raise ValueError(f"{path}: {name} has shape {shape}, expected ({n_off}, {n_leg}, ...): recalibrate")
    if n_off < 1 or np.any(np.diff(table.offsets_mm) <= 0):
        raise ValueError(f"{path}: the offsets must be increasing: recalibrate")
    return table


def _check_whole_counts(arrays: dict) -> None:
    # Counts stored as floats (or with fractions) would be truncated silently by astype(int64).
    for name in (*_COUNT_FIELDS, "leg_bins", "start_index"):
        values = np.asarray(arrays[name])
        if values.dtype.kind not in "iu" and not (values.dtype.kind == "f" and np.all(np.isfinite(values))
                                                 and np.all(values == np.round(values))):
            raise ValueError(f"{name} holds {values.dtype} values, not whole counts")


def validate_kick_table(table: KickTable, source: str | Path = "the kick table") -> KickTable:
    """Check that a kick table's counts can be outcomes of real kicks; a ValueError naming the first problem.

    Called on every table the env loads or is given, so that a damaged or hand-edited file fails
    at once with the reason, not later with a wrong probability.
    """
    def fail(problem: str):
        raise ValueError(f"{source}: {problem}; recreate the table with `python -m rldt_course calibrate`")

    offsets, shifts = np.asarray(table.offsets_mm), np.asarray(table.foot_shifts_mm)
    if offsets.ndim != 1 or len(offsets) < 1 or not np.all(np.isfinite(offsets)) or np.any(np.diff(offsets) <= 0):
        fail("the offsets must be a non-empty, finite, increasing list of mm")
    if shifts.ndim != 1 or len(shifts) < 1 or not np.all(np.isfinite(shifts)) or np.any(np.diff(shifts) <= 0):
        fail("the leg positions (foot_shifts_mm) must be a non-empty, finite, increasing list of mm")
    n_off, n_leg = len(offsets), len(shifts)
    if not (isinstance(table.start_index, (int, np.integer)) and 0 <= table.start_index < n_leg):
        fail(f"start_index={table.start_index!r} is not one of the {n_leg} leg positions (0..{n_leg - 1})")
    leg_bins = np.asarray(table.leg_bins)
    if leg_bins.shape != (n_leg,) or np.any(leg_bins < 0) or np.any(leg_bins >= n_leg_bins()):
        fail(f"leg_bins must hold one leg feature in 0..{n_leg_bins() - 1} per leg position")
    for name in _COUNT_FIELDS:
        counts = np.asarray(getattr(table, name))
        expected = (n_off, n_leg) if name != "ball_bins" else (n_off, n_leg, "n_ball_bins + 1")
        if counts.ndim != len(expected) or counts.shape[:2] != (n_off, n_leg):
            fail(f"{name} has shape {counts.shape}, expected {expected}")
        if np.any(counts < 0):
            fail(f"{name} holds negative counts")
    if table.ball_bins.shape[2] < 2:
        fail("ball_bins needs at least one ball bin and the 'no ball in view' bin")
    # Every kick ends one way (the env counts a kick that neither scored nor fell as a miss).
    outcomes = table.goals + table.misses + table.kick_falls
    if np.any(outcomes > table.kicks):
        cell = tuple(np.argwhere(outcomes > table.kicks)[0])
        fail(f"at offset {offsets[cell[0]]:g} mm, leg position {cell[1]}: goals + misses + falls "
             f"({table.goals[cell]} + {table.misses[cell]} + {table.kick_falls[cell]}) "
             f"are more than the kicks taken ({table.kicks[cell]})")
    if np.any(table.move_falls > table.arrivals):
        fail("some leg position has more falls on arrival than arrivals")
    return table


def _cumulative(counts) -> list[float]:
    total = float(sum(counts))
    out, running = [], 0.0
    for c in counts:
        running += c
        out.append(running / total)
    return out


class PenaltyKickTableEnv(gym.Env):
    """The section V penalty kick, sampled from the physics-calibrated kick table (fast).

    Parameters
    ----------
    ball_offset_mm : float or None
        Ball offset left of the penalty mark (mm) within the table's calibrated range; ``None``
        draws one per episode from the table's scoreable ranges (for the shipped table:
        ``SCOREABLE_BALL_OFFSETS_MM``, as in the physics env).
    table : KickTable, path or name, optional
        The kick table (default: the one shipped in ``rldt_course/data``).  ``"fixed_ball"`` is
        the shipped table of section VI's first experiment: the ball exactly 30 mm left, as in
        the paper's simulator ("every episode began with this exact setup"), 40 kicks per leg
        position.
    max_steps : int
        Episodes are truncated after this many steps.
    render_mode : {None, "rgb_array"}
        ``"rgb_array"``: a top-down sketch of the kick's set-up.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}
    max_reward = GOAL_REWARD

    def __init__(self, ball_offset_mm: float | None = 30.0, table: KickTable | str | Path | None = None,
                 max_steps: int = DEFAULT_MAX_STEPS, render_mode: str | None = None):
        self.table = validate_kick_table(table) if isinstance(table, KickTable) else load_kick_table(table)
        if len(self.table.foot_shifts_mm) != n_leg_bins():
            raise ValueError(
                f"the kick table has {len(self.table.foot_shifts_mm)} leg positions but the leg feature has "
                f"{n_leg_bins()} (the foot's workspace FOOT_SHIFT_RANGE_MM): recalibrate it with "
                "`python -m rldt_course calibrate`"
            )
        if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
            raise ValueError(f"max_steps={max_steps!r} must be a positive integer")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r} is not supported: use None or 'rgb_array'")
        self.ball_offset_mm = self._check_offset(ball_offset_mm)
        self.max_steps = int(max_steps)
        self.render_mode = render_mode
        t = self.table
        self.n_ball_bins = t.n_ball_bins
        self.n_leg_bins = n_leg_bins()
        self.observation_space = spaces.MultiDiscrete([self.n_ball_bins + 1, self.n_leg_bins])
        self.action_space = spaces.Discrete(3)
        # Random offsets come from the table's own scoreable ranges (for the shipped table these are
        # SCOREABLE_BALL_OFFSETS_MM, the physics env's; tests/test_kick_table.py checks it).
        self.scoreable_ranges = tuple(t.scoreable_ranges(SCOREABLE_RATE)) or ((float(t.offsets_mm[0]),
                                                                              float(t.offsets_mm[-1])),)
        self._compile()
        self._buffer: list[float] = []
        self._next = 0
        self._offset_mm = 0.0
        self._cell = 0
        self._leg = t.start_index
        self._quantile = 0
        self._state = (self.n_ball_bins, 0)
        self._steps = 0
        self._done = True
        self._observations: dict[tuple[int, int], np.ndarray] = {}

    def _check_offset(self, ball_offset_mm):
        value = check_ball_offset(ball_offset_mm)
        if value is None:
            return None
        low, high = float(self.table.offsets_mm[0]), float(self.table.offsets_mm[-1])
        if not low - 1e-9 <= value <= high + 1e-9:
            raise ValueError(
                f"ball offset {value} mm is outside the kick table's calibrated range {low:g}..{high:g} mm: "
                f"pick an offset in that range, or recalibrate with `python -m rldt_course calibrate --offsets ...`"
            )
        return value

    def _compile(self) -> None:
        """Turn the counts into per-cell Python lists the step function reads without numpy."""
        t = self.table
        n_off, n_leg = t.kicks.shape
        arrivals = t.arrivals.sum(axis=0)
        falls = t.move_falls.sum(axis=0)
        self._fall_on_arrival = [float(falls[j] / arrivals[j]) if arrivals[j] > 0 else 1.0 for j in range(n_leg)]
        self._fall_on_arrival[t.start_index] = 0.0  # the start is never arrived at by a MOVE that could fall there
        self._shift_mm = [float(v) for v in t.foot_shifts_mm]
        self._last_leg = n_leg - 1
        self._leg_bin = [int(v) for v in t.leg_bins]
        self._kick_goal, self._kick_fall = [], []
        self._bin_at = []
        for i in range(n_off):
            goal_row, fall_row, bin_row = [], [], []
            for j in range(n_leg):
                kicks, goals, falls_j = int(t.kicks[i, j]), int(t.goals[i, j]), int(t.kick_falls[i, j])
                if kicks == 0:
                    # Never kicked from (the robot never stood there): pool the nearest kicked offsets.
                    kicked = np.nonzero(t.kicks[:, j] > 0)[0]
                    if len(kicked):
                        near = kicked[np.argsort(np.abs(kicked - i), kind="stable")[:2]]
                        kicks, goals = int(t.kicks[near, j].sum()), int(t.goals[near, j].sum())
                        falls_j = int(t.kick_falls[near, j].sum())
                goal_row.append(goals / kicks if kicks else 0.0)
                fall_row.append(falls_j / kicks if kicks else 1.0)
                counts = t.ball_bins[i, j]
                if counts.sum() == 0:
                    seen = np.nonzero(t.ball_bins[i].sum(axis=1) > 0)[0]
                    counts = t.ball_bins[i, seen[np.argmin(np.abs(seen - j))]] if len(seen) else None
                if counts is None:
                    bin_row.append([self.n_ball_bins] * QUANTILE_LEVELS)
                    continue
                cumulative = _cumulative(counts.tolist())
                levels, b = [], 0
                for q in range(QUANTILE_LEVELS):
                    u = (q + 0.5) / QUANTILE_LEVELS
                    while cumulative[b] < u:
                        b += 1
                    levels.append(b)
                bin_row.append(levels)
            self._kick_goal.append(goal_row)
            self._kick_fall.append(fall_row)
            self._bin_at.append(bin_row)
        self._grid = [float(v) for v in t.offsets_mm]

    # --- random numbers ----------------------------------------------------------------------------
    def _uniform(self) -> float:
        if self._next >= len(self._buffer):
            self._buffer = self.np_random.random(1024).tolist()
            self._next = 0
        u = self._buffer[self._next]
        self._next += 1
        return u

    # --- the MDP ------------------------------------------------------------------------------------
    def _observation(self) -> np.ndarray:
        state = self._state
        observation = self._observations.get(state)
        if observation is None:
            observation = np.array(state, dtype=np.int64)
            observation.flags.writeable = False  # shared between steps: read-only
            self._observations[state] = observation
        return observation

    def _info(self, outcome):
        pixel = None if self._state[0] == self.n_ball_bins else BALL_BIN_PIXELS * self._state[0] + 0.5
        return {"outcome": outcome, "foot_shift_mm": self._shift_mm[self._leg],
                "ball_offset_mm": self._offset_mm, "ball_pixel_x": pixel}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._buffer, self._next = [], 0
        offset = self.ball_offset_mm
        if options:
            unknown = set(options) - {"ball_offset_mm"}
            if unknown:
                raise ValueError(f"unknown reset options {sorted(unknown)}: the only option is 'ball_offset_mm'")
            if "ball_offset_mm" in options:
                offset = self._check_offset(options["ball_offset_mm"])
        if offset is None:
            offset = draw_ball_offset(self.np_random, self.scoreable_ranges)
            offset = min(max(offset, self._grid[0]), self._grid[-1])
        self._offset_mm = float(offset)
        self._cell = self._grid_cell(self._offset_mm)
        self._leg = self.table.start_index
        self._quantile = int(self._uniform() * QUANTILE_LEVELS)
        self._state = (self._bin_at[self._cell][self._leg][self._quantile], self._leg_bin[self._leg])
        self._steps = 0
        self._done = False
        return self._observation(), self._info(None)

    def _grid_cell(self, offset: float) -> int:
        grid = self._grid
        if offset <= grid[0]:
            return 0
        if offset >= grid[-1]:
            return len(grid) - 1
        upper = 1
        while grid[upper] < offset:
            upper += 1
        low, high = grid[upper - 1], grid[upper]
        if offset == high:
            return upper
        return upper if self._uniform() < (offset - low) / (high - low) else upper - 1

    def step(self, action):
        if type(action) is not int or not 0 <= action <= 2:
            action = check_action(action, 3)
        if self._done:
            raise RuntimeError("the episode is over (terminated or truncated): call reset() before step()")
        self._steps += 1
        outcome = None
        if action == KICK:
            u = self._uniform()
            goal = self._kick_goal[self._cell][self._leg]
            if u < goal:
                outcome, reward = GOAL, GOAL_REWARD
            elif u < goal + self._kick_fall[self._cell][self._leg]:
                outcome, reward = FALL, FALL_REWARD
            else:
                outcome, reward = MISS, MISS_REWARD
            terminated = True
        else:
            leg = self._leg + 1 if action == MOVE_OUT else self._leg - 1
            if leg < 0 or leg > self._last_leg:
                # Past the foot's workspace (the feature's range): a fall, as in the physics env;
                # the leg stays where it was.
                outcome, reward, terminated = FALL, FALL_REWARD, True
                self._state = (self._state[0], self._leg_bin[self._leg])
            elif self._uniform() < self._fall_on_arrival[leg]:
                self._leg = leg
                outcome, reward, terminated = FALL, FALL_REWARD, True
                self._state = (self._state[0], self._leg_bin[leg])
            else:
                self._leg = leg
                reward, terminated = MOVE_REWARD, False
                self._state = (self._bin_at[self._cell][leg][self._quantile], self._leg_bin[leg])
        truncated = not terminated and self._steps >= self.max_steps
        self._done = terminated or truncated
        return self._observation(), reward, terminated, truncated, self._info(outcome)

    # --- pictures ------------------------------------------------------------------------------------
    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self.sketch()

    def sketch(self, scale: float = 400.0) -> np.ndarray:
        """Top-down sketch (H, W, 3) uint8 of the set-up near the ball: ball offset and free foot, 1 px = 2.5 mm."""
        width, height = 200, 160
        image = np.zeros((height, width, 3), dtype=np.uint8)
        image[:] = (40, 130, 50)
        cx = width // 2  # the penalty mark's column; +y (left) is to the image's left

        def column(y_m):
            return int(round(cx - y_m * scale))

        image[height // 2 - 1:height // 2 + 2, cx - 10:cx + 11] = 235  # the penalty mark
        image[height // 2 - 10:height // 2 + 11, cx - 1:cx + 2] = 235
        yy, xx = np.mgrid[0:height, 0:width]
        ball = (yy - height // 2) ** 2 + (xx - column(self._offset_mm / 1000)) ** 2 <= (0.0325 * scale) ** 2
        image[ball] = (255, 110, 0)
        # Feet 0.15 m behind the mark: the stance (right) foot under its hip at y = -0.05 m.
        foot_row = height // 2 + int(0.15 * scale * 0.5)
        for y_m, color in ((-0.05, (200, 200, 200)), (-0.05 + self._shift_mm[self._leg] / 1000, (240, 240, 255))):
            c = column(y_m)
            image[max(foot_row - 16, 0):foot_row + 16, max(c - 9, 0):min(c + 9, width)] = color
        return image
