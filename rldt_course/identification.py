"""System identification: the PyBullet kick's unknowns measured against the paper's own simulator.

Section VI reports measurements of the paper's Webots kick.  With the ball exactly 30 mm left of
the penalty mark the kick from the start did not score, 4 MOVE-OUTs (112 mm) scored 85 %, 3
(108 mm) 75 %; moving the ball 4 mm either way dropped the best position to 65 % or 75 %; with
the ball anywhere, offsets of 34-74 mm could not be scored from.  Those are targets for the
unknowns of our robot, as one calibrates a simulator against a real robot: never a learner's
result, only kicks.

The unknowns, each inside a range a 2009 Nao makes plausible (``RANGES``, with the reasons):

* where the robot stands sideways (the paper: the feet's centre 15 cm behind the mark; a walk
  to the ball ends a few centimetres off);
* the kick's noise: strike speed, backswing timing, the hip's sideways play and the foot's yaw;
* the free foot's start stance (the paper: 4 MOVE-OUTs put it 112 mm from the hip, so it started
  at 96 mm from the middle of the hips, 146 mm from the stance hip);
* the rounding of the toe's front corners, which the published footprint does not give.

The fit proposes with a cheap model and decides by kicking.  Kicks without the camera cost
0.2-0.4 s.  For each toe a **response scan** kicks once from the start for a grid of ball
offsets, foot yaws and sideways plays of the swing, with the other noise at its mean: whether
each kick scored.  Taking a leg position or a lateral placement as the ball moved relative to
the foot (4 mm per MOVE), the scan predicts every position's scoring rate for any placement and
noise by Monte Carlo, with no further kicks, and a seeded grid search **proposes** the
candidates closest to the targets (:func:`ranked`).  The scan is only a guide.  Measured
(:func:`scan_errors`, for the toe of 20 mm, feet centred, 2 mm of play, 0.035 rad of yaw, 24
kicks on the same draws per position):

* its grid is the largest error: one kick per node, 3 deg of yaw and 5 mm of play apart,
  interpolated, and the yaw cut at the grid's 3 deg where the draws reach 5 deg.  At the
  start it predicts 0.12 where the same set-up kicked with the same draws scores 0.17, at one
  MOVE-IN 0.04 against 0.33;
* taking a MOVE for the ball 4 mm farther right flips 0-3 of 24 outcomes per position (5 at
  one MOVE-IN): moving the foot also changes the stance the swing starts from, and the heading
  turns up to 3 deg more over six MOVEs than moving the ball would (10 mm toe, noise off);
* holding the strike speed and the backswing's timing at their means flips 0-1 of 24.

So the candidates are then **screened** by kicking each from every position (a few seeded
kicks), and the best few kicked again with new seeds (:func:`identify`): only checked kicks
choose, and the shipped robot is kicked beside them on the same draws.

``python -m rldt_course calibrate --identify`` runs it (about 23 minutes on two shared cores) and
prints each target beside its checked value; ``--identify --check`` kicks only the shipped robot.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rldt_course.nao.interface import FOOT_SHIFT_STEP_MM, GOAL, ROBOT_BEHIND_MARK_M

# The paper's measurements (section VI), the identification's targets.
PAPER_BALL_OFFSET_MM = 30.0
PAPER_TARGETS = {
    "start_rate_max": 0.15,  # "the kick from the start did not score" (done-when: 15 % or less)
    "best_moves": (3, 4),  # "shift the leg out 3 or 4 times"
    "best_rate": 0.85,
    "second_rate": 0.75,
    "shifted_best_rates": (0.65, 0.75),  # ball 4 mm either way
    "impossible_band_mm": (34.0, 74.0),
}

# Physical ranges of the unknowns (SI units) and why.
RANGES = {
    "feet_centre_y_m": ((-0.030, 0.030),
                        "lateral placement of the feet's centre from the mark's line; the paper places it on "
                        "the line, and a 2009 Nao's walk to the ball stops within a few centimetres"),
    "start_foot_shift_m": ((0.136, 0.160),
                           "free ankle from the stance hip at the start: from 4 mm of clearance between the "
                           "soles to the hip width of a standing Nao (152 mm); the paper's 96 mm from the "
                           "middle of the hips is 146 mm"),
    "swing_speed_spread": ((0.0, 0.10),
                           "strike speed 1 - U(0, this): a Nao's top speed drops up to 10 % with battery "
                           "voltage and motor temperature"),
    "strike_timing_spread": ((0.0, 0.02),
                             "backswing length +- U(this) s: one or two 10 ms motor-command cycles"),
    "swing_lateral_spread": ((0.0, 0.004),
                             "standard deviation of the foot's sideways place in the swing, m: 0.5-1 deg of "
                             "hip and ankle roll gear play at a 0.2-0.25 m leg"),
    "swing_yaw_spread": ((0.0, 0.035),
                         "standard deviation of the HipYawPitch angle in the swing, rad: up to 2 deg of "
                         "play and position error of the loaded joint"),
    "toe_corner_radius_m": ((0.010, 0.044),
                            "rounding of the toe's front corners: between a nearly square corner and a "
                            "half-disc across the 88 mm width (the published footprint gives neither)"),
}


@dataclass(frozen=True)
class RobotUnknowns:
    """One value of every unknown (see ``RANGES``)."""

    feet_centre_y_m: float
    start_foot_shift_m: float
    swing_speed_spread: float
    strike_timing_spread: float
    swing_lateral_spread: float
    swing_yaw_spread: float
    toe_corner_radius_m: float

    def check(self) -> None:
        """A ValueError naming every value outside its physical range."""
        bad = [f"{name}={getattr(self, name)!r} outside {low}..{high}"
               for name, ((low, high), _) in RANGES.items()
               if not low - 1e-12 <= getattr(self, name) <= high + 1e-12]
        if bad:
            raise ValueError("unknowns outside their physical ranges: " + "; ".join(bad))


def identified() -> RobotUnknowns:
    """The values the shipped robot uses (the defaults of the URDF, the kick engine and the robot)."""
    from rldt_course.nao.kick_engine import KickParameters
    from rldt_course.nao.robot import FEET_CENTRE_Y_M

    prm = KickParameters()
    return RobotUnknowns(FEET_CENTRE_Y_M, prm.start_foot_shift, prm.swing_speed_spread, prm.strike_timing_spread,
                         prm.swing_lateral_spread, prm.swing_yaw_spread, toe_corner_radius(_shipped_urdf()))


def toe_corner_radius(urdf: str | Path) -> float:
    """The radius of the toe's corner cylinders in a Nao URDF (its left foot), m."""
    import xml.etree.ElementTree as ET

    radii = {float(c.get("radius")) for c in ET.parse(urdf).getroot().findall("link[@name='LFoot']/collision/geometry/cylinder")}
    if len(radii) != 1:
        raise ValueError(f"{urdf}: the left foot should have toe corner cylinders of one radius, found {sorted(radii)}")
    return radii.pop()


def _shipped_urdf() -> Path:
    from rldt_course.nao.urdf import urdf_path

    return urdf_path()


def _urdf_dir() -> Path:
    return Path(__file__).resolve().parents[1] / "robots" / "nao_urdf"


def _load_generator():
    """robots/nao_urdf/generate_urdf.py of the checkout, as a module (it is a script, not part of the package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("generate_urdf", _urdf_dir() / "generate_urdf.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def urdf_with_toe(corner_radius_m: float, directory: str | Path | None = None) -> Path:
    """A Nao URDF whose toe corners have the given radius (the shipped one if it has it, else generated)."""
    shipped = _shipped_urdf()
    if abs(toe_corner_radius(shipped) - corner_radius_m) < 1e-9:
        return shipped
    if not (_urdf_dir() / "generate_urdf.py").is_file():
        raise FileNotFoundError(
            f"another toe ({1000 * corner_radius_m:g} mm) needs robots/nao_urdf/generate_urdf.py of a checkout "
            "of rldt-course: run the identification there"
        )
    generate_urdf = _load_generator()
    directory = Path(directory or tempfile.gettempdir())
    path = directory / f"nao_toe{1000 * corner_radius_m:.1f}mm.urdf"
    text = generate_urdf.build_urdf(corner_radius_m)
    if not path.is_file() or path.read_text() != text:
        # Written whole and renamed: processes of one fit share the file, none may read half of it.
        temporary = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        temporary.write_text(text)
        temporary.replace(path)
    return path


def make_robot(unknowns: RobotUnknowns, urdf_path: str | Path | None = None):
    """The PyBullet Nao with these unknowns, the ball placed exactly (section VI's first experiment)."""
    from rldt_course.nao.kick_engine import KickParameters
    from rldt_course.nao.robot import PyBulletNao

    unknowns.check()
    if urdf_path is None:
        urdf_path = urdf_with_toe(unknowns.toe_corner_radius_m)
    prm = KickParameters(start_foot_shift=unknowns.start_foot_shift_m,
                         swing_speed_spread=unknowns.swing_speed_spread,
                         strike_timing_spread=unknowns.strike_timing_spread,
                         swing_lateral_spread=unknowns.swing_lateral_spread,
                         swing_yaw_spread=unknowns.swing_yaw_spread)
    return PyBulletNao(urdf_path=urdf_path, kick_parameters=prm, ball_jitter_std_mm=0.0,
                       feet_centre_xy=(-ROBOT_BEHIND_MARK_M, unknowns.feet_centre_y_m))


# ------------------------------------------------------------------------------ response scan
@dataclass
class ResponseScan:
    """Goals of single kicks from the start, by ball offset, foot yaw and the hip's sideways play.

    ``goals[i, j, k]`` is 1.0 if the kick with the ball ``offsets_mm[i]`` left of the mark, the
    hip yaw ``yaws_rad[j]`` and the swing's sideways play ``laterals_m[k]`` scored, taken with
    the feet's centre on the mark's line, at the mean strike speed ``speed`` and no timing jitter
    (the scans show neither moves the outcome much).  A placement ``y`` mm or ``m`` MOVE-OUTs
    act as the ball ``y + 4 m`` mm farther right.  The play is its own axis: it moves the foot
    sideways *during* the swing, so the foot meets the ball moving a little sideways too, which
    turns the ball more than moving the ball by as much would.
    """

    toe_corner_radius_m: float
    start_foot_shift_m: float
    offsets_mm: np.ndarray
    yaws_rad: np.ndarray
    laterals_m: np.ndarray
    speed: float
    goals: np.ndarray
    workspace_mm: tuple[float, float]

    def goal_probability(self, offsets_mm: np.ndarray, yaws_rad: np.ndarray, laterals_m: np.ndarray) -> np.ndarray:
        """Trilinear interpolation of the goals in offset, yaw and play (arrays of one shape)."""
        result = np.zeros(np.shape(offsets_mm))
        corners = [_weights(self.offsets_mm, offsets_mm), _weights(self.yaws_rad, yaws_rad),
                   _weights(self.laterals_m, laterals_m)]
        for (i, wi), (j, wj), (k, wk) in itertools.product(*corners):
            result += wi * wj * wk * self.goals[i, j, k]
        return result


def _weights(grid: np.ndarray, x: np.ndarray):
    """The two neighbouring grid indices of each x and their linear weights (x clipped to the grid)."""
    x = np.clip(np.asarray(x, dtype=float), grid[0], grid[-1])
    if len(grid) == 1:
        zero = np.zeros(np.shape(x), dtype=int)
        return [(zero, np.ones(np.shape(x)))]
    i = np.clip(np.searchsorted(grid, x) - 1, 0, len(grid) - 2)
    w = (x - grid[i]) / (grid[i + 1] - grid[i])
    return [(i, 1.0 - w), (i + 1, w)]


def response_scan(toe_corner_radius_m: float, start_foot_shift_m: float, offsets_mm=None, yaws_rad=None,
                  laterals_m=None, speed_spread: float = 0.05, progress: bool = True) -> ResponseScan:
    """Kick once from the start for every (ball offset, yaw, play) of the grid, noise otherwise off."""
    from rldt_course.nao.kick_engine import KickVariation

    offsets = np.asarray(np.arange(-20.0, 100.1, 2.0) if offsets_mm is None else offsets_mm, dtype=float)
    yaws = np.asarray(np.radians([-3.0, 0.0, 3.0]) if yaws_rad is None else yaws_rad, dtype=float)
    laterals = np.asarray([-0.005, 0.0, 0.005] if laterals_m is None else laterals_m, dtype=float)
    speed = 1.0 - speed_spread / 2
    unknowns = RobotUnknowns(0.0, start_foot_shift_m, 0.0, 0.0, 0.0, 0.0, toe_corner_radius_m)
    robot = make_robot(unknowns)
    goals = np.zeros((len(offsets), len(yaws), len(laterals)))
    try:
        for (i, b), (j, yaw), (k, lateral) in itertools.product(enumerate(offsets), enumerate(yaws),
                                                                enumerate(laterals)):
            robot.reset(float(b), np.random.default_rng(0))
            result = robot.kick(KickVariation(speed=speed, hip_yaw=float(yaw), lateral=float(lateral)))
            goals[i, j, k] = float(result.outcome == GOAL)
        workspace = robot.foot_shift_range_mm
    finally:
        robot.close()
    if progress:
        print(f"  scanned toe corner {1000 * toe_corner_radius_m:.0f} mm: {goals.size} kicks", flush=True)
    return ResponseScan(toe_corner_radius_m, start_foot_shift_m, offsets, yaws, laterals, speed, goals, workspace)


def predicted_rates(scan: ResponseScan, unknowns: RobotUnknowns, positions, ball_offset_mm: float,
                    samples: int = 4000, seed: int = 0, jitter_mm: float = 0.0) -> np.ndarray:
    """Each position's goal rate predicted from the scan by Monte Carlo over the kick's noise.

    ``jitter_mm``: the ball's placement noise (per axis; its sideways part moves the ball).
    """
    rng = np.random.default_rng(seed)
    lateral = unknowns.swing_lateral_spread * np.clip(rng.standard_normal(samples), -2.5, 2.5)
    yaw = unknowns.swing_yaw_spread * np.clip(rng.standard_normal(samples), -2.5, 2.5)
    ball = jitter_mm * np.clip(rng.standard_normal(samples), -3.0, 3.0)
    rates = []
    for m in positions:
        equivalent = ball_offset_mm + ball - 1000 * unknowns.feet_centre_y_m - FOOT_SHIFT_STEP_MM * m
        rates.append(float(scan.goal_probability(equivalent, yaw, lateral).mean()))
    return np.asarray(rates)


def predicted_band(scan: ResponseScan, unknowns: RobotUnknowns, jitter_mm: float = 3.0,
                   rate: float | None = None) -> tuple[list[float], list[bool]]:
    """Which ball offsets (1 mm grid, within the scan's reach) some workspace position scores from at ``rate``.

    The random-ball experiment's ball is placed by hand (``jitter_mm`` per axis).
    """
    from rldt_course.envs.penalty_kick import SCOREABLE_RATE

    rate = SCOREABLE_RATE if rate is None else rate
    low, high = scan.workspace_mm
    start = 1000 * scan.start_foot_shift_m
    moves = [m for m in range(-20, 40) if low - 1e-6 <= start + FOOT_SHIFT_STEP_MM * m <= high + 1e-6]
    shift = 1000 * unknowns.feet_centre_y_m
    first = scan.offsets_mm[0] + shift + FOOT_SHIFT_STEP_MM * max(moves)
    last = scan.offsets_mm[-1] + shift + FOOT_SHIFT_STEP_MM * min(moves)
    offsets = [float(b) for b in np.arange(math.ceil(max(first, 0.0)), math.floor(last) + 1)]
    scoreable = [bool(max(predicted_rates(scan, unknowns, moves, b, samples=1000, jitter_mm=jitter_mm)) >= rate)
                 for b in offsets]
    return offsets, scoreable


def _runs(offsets, flags) -> list[tuple[float, float]]:
    runs, start = [], None
    for b, ok in zip(offsets, flags):
        if ok and start is None:
            start = b
        if not ok and start is not None:
            runs.append((start, previous))
            start = None
        previous = b
    if start is not None:
        runs.append((start, offsets[-1]))
    return runs


@dataclass
class ScanErrors:
    """Where a scan's prediction and the robot's kicks part, per position (goals per kick).

    ``predicted``: the scan's Monte Carlo rate.  ``from_start``: real kicks of the scan's
    set-up (from the start, the ball ``4 m`` mm farther right, speed at the scan's mean, no
    timing jitter) with the yaw and play drawn as the robot draws them; it differs from
    ``predicted`` only by the scan's grid.  ``from_position_mean``: kicks from the position
    itself, speed and timing at their means; it differs from ``from_start`` only by taking a
    MOVE for the ball 4 mm farther right.  ``from_position``: the robot's own kicks, all noise
    drawn.  ``equivalence_flips`` and ``timing_flips`` count kicks (same draws) whose outcome
    changed between the last two pairs of columns.
    """

    positions: list[int]
    kicks: int
    predicted: list[float]
    from_start: list[float]
    from_position_mean: list[float]
    from_position: list[float]
    equivalence_flips: list[int]
    timing_flips: list[int]

    def lines(self) -> list[str]:
        """The table as text."""
        rows = [f"  {'position':>8} {'scan':>6} {'start':>6} {'moved':>6} {'kicked':>6} "
                f"{'flips MOVE=4 mm':>16} {'flips speed/timing':>19}   ({self.kicks} kicks each, same draws)"]
        for i, m in enumerate(self.positions):
            rows.append(f"  {m:>+8d} {self.predicted[i]:6.2f} {self.from_start[i]:6.2f} {self.from_position_mean[i]:6.2f} "
                        f"{self.from_position[i]:6.2f} {self.equivalence_flips[i]:>16d} {self.timing_flips[i]:>19d}")
        return rows


def scan_errors(scan: ResponseScan, unknowns: RobotUnknowns, kicks: int = 24, seed: int = 7,
                positions=range(-1, 9)) -> ScanErrors:
    """Measure why ``scan`` mispredicts ``unknowns``: its grid, its MOVE = 4 mm, its mean speed and timing.

    Three kicks per draw of the noise and position (see :class:`ScanErrors`); about
    ``3 * kicks`` kicks per position.
    """
    from rldt_course.nao.kick_engine import KickVariation

    positions = list(positions)
    setup = RobotUnknowns(0.0, scan.start_foot_shift_m, 0.0, 0.0, 0.0, 0.0, scan.toe_corner_radius_m)
    scan_robot, robot = make_robot(setup), make_robot(unknowns)
    mean_speed = 1.0 - unknowns.swing_speed_spread / 2
    columns = {name: [] for name in ("start", "mean", "kicked", "equivalence", "timing")}

    def goal(which, offset, moves, variation):
        which.reset(float(offset), np.random.default_rng(0))
        for _ in range(abs(moves)):
            which.shift_foot(1 if moves > 0 else -1)
            if which.has_fallen():
                return 0
        return int(which.kick(variation).outcome == GOAL)

    try:
        for m in positions:
            counts = dict.fromkeys(columns, 0)
            for i in range(kicks):
                drawn = KickVariation.draw(np.random.default_rng([seed, i]), robot.kick_parameters)
                equivalent = PAPER_BALL_OFFSET_MM - 1000 * unknowns.feet_centre_y_m - FOOT_SHIFT_STEP_MM * m
                start = goal(scan_robot, equivalent, 0,
                             dataclasses.replace(drawn, speed=scan.speed, backswing_offset=0.0))
                mean = goal(robot, PAPER_BALL_OFFSET_MM, m,
                            dataclasses.replace(drawn, speed=mean_speed, backswing_offset=0.0))
                kicked = goal(robot, PAPER_BALL_OFFSET_MM, m, drawn)
                counts["start"] += start
                counts["mean"] += mean
                counts["kicked"] += kicked
                counts["equivalence"] += start != mean
                counts["timing"] += mean != kicked
            for name, value in counts.items():
                columns[name].append(value)
    finally:
        scan_robot.close()
        robot.close()
    return ScanErrors(positions, kicks, [float(r) for r in predicted_rates(scan, unknowns, positions,
                                                                           PAPER_BALL_OFFSET_MM)],
                      [c / kicks for c in columns["start"]], [c / kicks for c in columns["mean"]],
                      [c / kicks for c in columns["kicked"]], columns["equivalence"], columns["timing"])


NOISE_SOURCES = ("all", "none", "yaw", "play", "speed and timing", "ball")


def goal_sources(unknowns: RobotUnknowns, ball_offset_mm: float, moves: int, kicks: int = 24, seed: int = 11,
                 jitter_mm: float | None = None) -> dict[str, float]:
    """Goals per kick from one position with each source of noise alone (``NOISE_SOURCES``).

    "all": the robot's own noise and the ball placed by hand (``jitter_mm``, default the
    robot's ``BALL_PLACEMENT_JITTER_MM``), as in the random-ball table; "none": no noise at
    all; the others: that source alone, the rest at its mean.  Kick ``i`` draws the same
    noise in every column, so a column differs from "none" only by its source: where a band of
    offsets should be impossible, this says which noise scores there.
    """
    from rldt_course.nao.kick_engine import KickVariation
    from rldt_course.nao.robot import BALL_PLACEMENT_JITTER_MM

    jitter_mm = BALL_PLACEMENT_JITTER_MM if jitter_mm is None else float(jitter_mm)
    robot = make_robot(unknowns)
    prm = robot.kick_parameters
    mean = KickVariation(speed=1.0 - prm.swing_speed_spread / 2)
    rates = {}
    try:
        for source in NOISE_SOURCES:
            goals = 0
            for i in range(kicks):
                robot.ball_jitter_std_mm = jitter_mm if source in ("all", "ball") else 0.0
                robot.reset(float(ball_offset_mm), np.random.default_rng([seed, i]))
                drawn = KickVariation.draw(np.random.default_rng([seed, i, 1]), prm)
                variation = {"all": drawn, "none": mean, "ball": mean,
                             "yaw": dataclasses.replace(mean, hip_yaw=drawn.hip_yaw),
                             "play": dataclasses.replace(mean, lateral=drawn.lateral),
                             "speed and timing": dataclasses.replace(mean, speed=drawn.speed,
                                                                     backswing_offset=drawn.backswing_offset)}[source]
                for _ in range(abs(moves)):
                    robot.shift_foot(1 if moves > 0 else -1)
                    if robot.has_fallen():
                        break
                if not robot.has_fallen() and robot.kick(variation).outcome == GOAL:
                    goals += 1
            rates[source] = goals / kicks
    finally:
        robot.close()
    return rates


# ------------------------------------------------------------------------------ targets
@dataclass
class Achieved:
    """What a robot's kicks gave, beside the paper's targets."""

    positions: list[int]
    rates: list[float]  # ball at 30 mm, per position (MOVE-OUTs from the start)
    shifted_rates: tuple[float, float]  # the best position's rate with the ball 4 mm right / left
    best_moves: int
    second_rate: float
    impossible_band_mm: tuple | None = None  # None: not measured; (): measured, no band

    @property
    def start_rate(self) -> float:
        return self.rates[self.positions.index(0)]

    @property
    def best_rate(self) -> float:
        return max(self.rates)

    @property
    def positions_at_70(self) -> int:
        return sum(r >= 0.70 for r in self.rates)


def summarize(positions, rates, shifted_rates) -> Achieved:
    order = np.argsort(-np.asarray(rates, dtype=float), kind="stable")  # ties: the first, as verify's argmax
    return Achieved(list(positions), [float(r) for r in rates], tuple(float(v) for v in shifted_rates),
                    int(list(positions)[order[0]]), float(rates[order[1]]))


def loss(achieved: Achieved) -> float:
    """Distance from the paper's shape (0 when every target is met)."""
    t = PAPER_TARGETS
    total = max(0.0, achieved.start_rate - t["start_rate_max"]) ** 2
    total += 0.0 if achieved.best_moves in t["best_moves"] else 0.05
    total += (achieved.best_rate - t["best_rate"]) ** 2 + (achieved.second_rate - t["second_rate"]) ** 2
    low, high = t["shifted_best_rates"]
    for rate in achieved.shifted_rates:
        total += max(0.0, rate - high, low - rate) ** 2
    total += 0.02 * max(0, achieved.positions_at_70 - 3)
    return float(total)


def ranked(scans: dict[float, ResponseScan], grid: dict[str, list[float]], fixed: dict[str, float],
           positions=range(-20, 40), top: int = 1) -> list[tuple[RobotUnknowns, Achieved, float]]:
    """The ``top`` grid points of ``grid`` (with ``fixed`` values) whose predicted rates are closest to the targets.

    Rates are predicted for the ``positions`` (MOVE-OUTs) inside each scan's workspace.  At most
    one point per (toe, placement) is kept: the scan's errors shift where the best position lies
    (a MOVE is not exactly the ball 4 mm farther right), so the checked stage gets candidates
    that differ where the scan is least sure, not ten neighbours of one point.
    """
    best: dict[tuple[float, float], tuple[RobotUnknowns, Achieved, float]] = {}
    names = list(grid)
    for corner, scan in scans.items():
        low, high = scan.workspace_mm
        start = 1000 * scan.start_foot_shift_m
        reachable = [m for m in positions if low - 1e-6 <= start + FOOT_SHIFT_STEP_MM * m <= high + 1e-6]
        for values in itertools.product(*(grid[n] for n in names)):
            unknowns = RobotUnknowns(**fixed, **dict(zip(names, values)), toe_corner_radius_m=corner,
                                     start_foot_shift_m=scan.start_foot_shift_m)
            rates = predicted_rates(scan, unknowns, reachable, PAPER_BALL_OFFSET_MM)
            m_best = reachable[int(np.argmax(rates))]
            shifted = [predicted_rates(scan, unknowns, [m_best], PAPER_BALL_OFFSET_MM + d)[0] for d in (-4.0, 4.0)]
            achieved = summarize(reachable, rates, shifted)
            score = loss(achieved)
            key = (corner, unknowns.feet_centre_y_m)
            if key not in best or score < best[key][2]:
                best[key] = (unknowns, achieved, score)
    return sorted(best.values(), key=lambda entry: entry[2])[:top]


def search(scans: dict[float, ResponseScan], grid: dict[str, list[float]], fixed: dict[str, float],
           positions=range(-20, 40)) -> tuple[RobotUnknowns, Achieved, float]:
    """The grid point whose predicted rates are closest to the targets (the first of :func:`ranked`)."""
    return ranked(scans, grid, fixed, positions, top=1)[0]


def verify(unknowns: RobotUnknowns, kicks: int = 40, seed: int = 0, positions=None,
           progress: bool = True, start_kicks: int | None = None) -> Achieved:
    """Kick the physics robot itself from every position in its workspace (and the best with the ball 4 mm off).

    ``start_kicks`` (default ``kicks``) kicks the start position more often: its target is a
    threshold (15 % or less), and 40 kicks put 15 % and 20 % within one standard error.
    Kick ``i`` of every position and every robot uses the generator ``[seed, i]``, so two
    robots are compared on the same draws of the noise (common random numbers).
    """
    robot = make_robot(unknowns)
    try:
        low, high = robot.foot_shift_range_mm
        start = 1000 * unknowns.start_foot_shift_m
        if positions is None:
            positions = [m for m in range(-20, 40) if low - 1e-6 <= start + FOOT_SHIFT_STEP_MM * m <= high + 1e-6]
        rates = [goal_rate(robot, PAPER_BALL_OFFSET_MM, m, start_kicks if m == 0 and start_kicks else kicks, seed)
                 for m in positions]
        if progress:
            print("  " + "  ".join(f"{m:+d}: {r:.2f}" for m, r in zip(positions, rates)), flush=True)
        m_best = positions[int(np.argmax(rates))]
        shifted = [goal_rate(robot, PAPER_BALL_OFFSET_MM + d, m_best, kicks, seed) for d in (-4.0, 4.0)]
    finally:
        robot.close()
    return summarize(positions, rates, shifted)


@dataclass
class Checked:
    """A candidate robot judged by kicking it: its checked values, their loss, the kicks per position."""

    unknowns: RobotUnknowns
    achieved: Achieved
    loss: float
    kicks: int
    label: str = ""


def _check_one(unknowns: RobotUnknowns, kicks: int, seed: int, start_kicks: int | None, label: str) -> Checked:
    achieved = verify(unknowns, kicks=kicks, seed=seed, progress=False, start_kicks=start_kicks)
    return Checked(unknowns, achieved, loss(achieved), kicks, label)


def check_candidates(candidates, kicks: int, seed: int = 0, start_kicks: int | None = None, jobs: int = 2,
                     progress: bool = True) -> list[Checked]:
    """Kick every candidate from every position (``kicks`` each, seeded) and rank them by the checked loss.

    ``candidates``: ``(label, RobotUnknowns)`` pairs.  Candidates run in ``jobs`` processes; the
    ranking is :func:`choose`'s.
    """
    from joblib import Parallel, delayed

    candidates = list(candidates)
    checked = Parallel(n_jobs=jobs)(delayed(_check_one)(u, kicks, seed, start_kicks, label)
                                    for label, u in candidates)
    ranking = choose(checked)
    if progress:
        for entry in ranking:
            rates = "  ".join(f"{m:+d}: {r:.2f}" for m, r in zip(entry.achieved.positions, entry.achieved.rates))
            print(f"  checked ({entry.kicks} kicks) loss {entry.loss:.4f}  {entry.label:<28} {rates}  "
                  f"4 mm off: {entry.achieved.shifted_rates[0]:.2f}/{entry.achieved.shifted_rates[1]:.2f}",
                  flush=True)
    return ranking


def neighbours(unknowns: RobotUnknowns, steps: dict[str, float]) -> list[RobotUnknowns]:
    """The robots one grid step away from ``unknowns`` along each named unknown, inside its range."""
    result = []
    for name, step in steps.items():
        (low, high), _ = RANGES[name]
        for sign in (-1, 1):
            value = round(getattr(unknowns, name) + sign * step, 6)
            if low - 1e-12 <= value <= high + 1e-12:
                result.append(dataclasses.replace(unknowns, **{name: value}))
    return result


def finalists_of(screened: list[Checked], n: int, keep: str = "shipped") -> list[Checked]:
    """The ``n`` best of a screen (best first, :func:`choose`) and the robot labelled ``keep`` if it is not among them.

    The shipped robot always reaches the final, so the chosen one has been kicked beside it on
    the same draws.
    """
    if n < 1:
        raise ValueError(f"finalists={n!r}: keep at least one screened robot")
    ranking = choose(screened)
    final = ranking[:n]
    final += [c for c in ranking[n:] if c.label == keep]
    return final


def choose(checked: list[Checked]) -> list[Checked]:
    """Checked candidates best first: by the loss of their checked values; a tie goes to the fewer positions at 70 %.

    Only kicked values decide: the scan that proposed a candidate has no say here.
    """
    return sorted(checked, key=lambda c: (round(c.loss, 12), c.achieved.positions_at_70, c.label))


def goal_rate(robot, ball_offset_mm: float, moves: int, kicks: int, seed: int = 0) -> float:
    """Goals per kick of ``kicks`` seeded episodes: ``moves`` MOVE-OUTs (MOVE-INs if negative), then KICK."""
    goals = 0
    for i in range(kicks):
        robot.reset(ball_offset_mm, np.random.default_rng([seed, i]))
        for _ in range(abs(moves)):
            robot.shift_foot(1 if moves > 0 else -1)
            if robot.has_fallen():
                break
        if not robot.has_fallen() and robot.kick().outcome == GOAL:
            goals += 1
    return goals / kicks


def impossible_band(table, rate: float | None = None) -> tuple[float, float] | None:
    """The first gap between scoreable offset ranges of a kick table (None if there is none)."""
    from rldt_course.envs.penalty_kick import SCOREABLE_RATE

    ranges = table.scoreable_ranges(SCOREABLE_RATE if rate is None else rate)
    if len(ranges) < 2:
        return None
    return (ranges[0][1], ranges[1][0])


def band_lines(table) -> list[str]:
    """The random-ball table's best position per offset (goals per kick, and which MOVE-OUTs), as text."""
    from rldt_course.envs.penalty_kick import SCOREABLE_RATE

    rates = np.nan_to_num(table.goal_rate(), nan=0.0)
    best = rates.argmax(axis=1)
    cells = [f"{o:g}: {rates[i, best[i]]:.2f} ({int(best[i]) - table.start_index:+d})"
             for i, o in enumerate(table.offsets_mm)]
    return [f"  random-ball table, best position per ball offset (mm: goals per kick (MOVE-OUTs); "
            f"scoreable from {SCOREABLE_RATE:.2f}, {int(table.kicks.max())} kicks per cell):",
            "    " + "  ".join(cells)]


def report_lines(unknowns: RobotUnknowns, achieved: Achieved) -> list[str]:
    """Each unknown with its range and each target beside its achieved value, as text."""
    t = PAPER_TARGETS
    lines = ["identified unknowns (value, physical range):"]
    for name, ((low, high), why) in RANGES.items():
        lines.append(f"  {name:<22} {getattr(unknowns, name):9.4f}   [{low:g}, {high:g}]   {why}")
    lines.append(f"  placement: feet's centre {1000 * unknowns.feet_centre_y_m:+.0f} mm from the mark's line "
                 f"(left +), {1000 * ROBOT_BEHIND_MARK_M:.0f} mm behind it; the paper: on the line, 150 mm behind")
    rates = "  ".join(f"{m:+d}: {r:.2f}" for m, r in zip(achieved.positions, achieved.rates))
    lines += ["targets (the paper's simulator) beside the achieved values, ball 30 mm left:",
              f"  goals per kick by MOVE-OUTs   {rates}",
              f"  start kick                    paper: did not score (<= {t['start_rate_max']:.2f})   "
              f"achieved {achieved.start_rate:.2f}",
              f"  best position                 paper: +3 or +4 at {t['best_rate']:.2f}   "
              f"achieved {achieved.best_moves:+d} at {achieved.best_rate:.2f}",
              f"  second best                   paper: {t['second_rate']:.2f}   achieved {achieved.second_rate:.2f}",
              f"  positions scoring >= 70 %     paper: 2 (85 %, 75 %)   achieved {achieved.positions_at_70}",
              f"  best, ball 4 mm right / left  paper: {t['shifted_best_rates'][0]:.2f} / "
              f"{t['shifted_best_rates'][1]:.2f} (either order)   achieved {achieved.shifted_rates[0]:.2f} / "
              f"{achieved.shifted_rates[1]:.2f}"]
    band = t["impossible_band_mm"]
    lines.append(f"  impossible band (random ball) paper: {band[0]:g}-{band[1]:g} mm   kick table: "
                 + ("not measured here (recalibrate the tables, then run --identify --check)"
                    if achieved.impossible_band_mm is None else "none, one scoreable range"
                    if not achieved.impossible_band_mm else
                    f"between {achieved.impossible_band_mm[0]:g} and {achieved.impossible_band_mm[1]:g} mm"))
    return lines


def propose(corners_m=(0.010, 0.015, 0.020), top: int = 6, jobs: int = 2, progress: bool = True):
    """Stage 1: scan each toe and return (scans, the ``top`` proposals of :func:`ranked`)."""
    import time

    from joblib import Parallel, delayed

    started = time.perf_counter()
    start = 0.146  # the paper's own number: 4 MOVE-OUTs put the foot 112 mm from the hip (96 + 16)
    for corner in corners_m:  # the URDFs, written once before the workers read them
        urdf_with_toe(corner)
    scans = dict(zip(corners_m, Parallel(n_jobs=jobs)(delayed(response_scan)(c, start, progress=False)
                                                      for c in corners_m)))
    grid = {"feet_centre_y_m": list(np.round(np.arange(-0.030, 0.0301, 0.002), 4)),
            "swing_lateral_spread": [0.0, 0.001, 0.002, 0.003, 0.004],
            "swing_yaw_spread": [0.0, 0.009, 0.017, 0.026, 0.035]}
    # The strike speed and the backswing's timing hardly move the outcome (scan_errors: 0-1 of
    # 24 kicks flip when both are held at their means): the scan holds them at the middle of
    # their ranges, and so do the candidates.
    fixed = {"swing_speed_spread": 0.05, "strike_timing_spread": 0.01}
    proposed = ranked(scans, grid, fixed, top=top)
    if progress:
        print(f"scanned {len(scans)} toes ({sum(scan.goals.size for scan in scans.values())} kicks, "
              f"{time.perf_counter() - started:.0f} s); proposals (scan-predicted rates):", flush=True)
        for i, (u, predicted, score) in enumerate(proposed, 1):
            print(f"  scan #{i} loss {score:.4f}  {_describe(u)}  " + "  ".join(
                f"{m:+d}: {r:.2f}" for m, r in zip(predicted.positions, predicted.rates)), flush=True)
    return scans, proposed


def screen_candidates(proposed, shipped: RobotUnknowns) -> list[tuple[str, RobotUnknowns]]:
    """The robots the screen kicks: the shipped one, the scan's proposals, the shipped one's grid neighbours.

    The neighbours are there because the scan's errors are largest exactly where the targets'
    margins are (the start kick, the best position's rate).  A robot proposed twice is kicked once.
    """
    steps = {"feet_centre_y_m": 0.002, "swing_lateral_spread": 0.001, "swing_yaw_spread": 0.009}
    candidates = [("shipped", shipped)]
    candidates += [(f"scan #{i}", u) for i, (u, _, _) in enumerate(proposed, 1)]
    candidates += [(f"shipped, {name} {getattr(u, name):g}", u)
                   for u in neighbours(shipped, steps) for name in steps if getattr(u, name) != getattr(shipped, name)]
    unique: dict[RobotUnknowns, str] = {}
    for label, u in candidates:
        unique.setdefault(u, label)
    return [(label, u) for u, label in unique.items()]


def identify(kicks: int = 40, seed: int = 0, corners_m=(0.010, 0.015, 0.020), top: int = 6,
             screen_kicks: int = 16, finalists: int = 3, start_kicks: int | None = None, jobs: int = 2,
             progress: bool = True) -> tuple[RobotUnknowns, Achieved]:
    """Scan, propose, then judge by kicking: returns the chosen (unknowns, checked values) and prints the comparison.

    1. **Scan** each toe (:func:`response_scan`) and **propose** the ``top`` grid points whose
       scan-predicted rates are closest to the targets (:func:`propose`, :func:`ranked`).
    2. **Screen**: kick every proposal, the shipped robot and its neighbours on the search grid
       (:func:`screen_candidates`) from every position, ``screen_kicks`` seeded kicks each
       (:func:`check_candidates`).  The scan is only a guide: it predicts a position's rate from
       kicks at the start (a MOVE taken as the ball 4 mm farther right) and from a 3 x 3 grid of
       yaw and play, and both are off by as much as the targets' margins (:func:`scan_errors`).
    3. **Final**: the ``finalists`` best screened robots are kicked again with new seeds
       (``seed + 1``, so the verdict is not the screen's luck), ``kicks`` per position and
       ``start_kicks`` (default twice ``kicks``) from the start; the best by the checked loss is
       chosen.  The shipped robot takes part in every stage, so the fit never picks a robot that
       kicked worse than it.
    """
    import time

    started = time.perf_counter()
    start_kicks = 2 * kicks if start_kicks is None else start_kicks
    scans, proposed = propose(corners_m, top, jobs, progress)
    candidates = screen_candidates(proposed, identified())
    if progress:
        print(f"screen: {len(candidates)} robots x {screen_kicks} kicks per position", flush=True)
    screened = check_candidates(candidates, screen_kicks, seed, jobs=jobs, progress=progress)
    final_set = finalists_of(screened, finalists)
    if progress:
        print(f"final: {len(final_set)} robots x {kicks} kicks per position ({start_kicks} from the start), "
              f"seed {seed + 1}", flush=True)
    final = check_candidates([(c.label, c.unknowns) for c in final_set], kicks, seed + 1,
                             start_kicks=start_kicks, jobs=jobs, progress=progress)
    chosen = final[0]
    if chosen.label == "shipped":  # the shipped random-ball table describes this robot
        from rldt_course.envs.kick_table import load_kick_table

        chosen.achieved.impossible_band_mm = impossible_band(load_kick_table()) or ()
    if progress:
        print(f"chosen: {chosen.label} ({_describe(chosen.unknowns)}), checked loss {chosen.loss:.4f}; "
              f"{time.perf_counter() - started:.0f} s in all", flush=True)
        _print_choice(chosen, final, scans)
    return chosen.unknowns, chosen.achieved


def _print_choice(chosen: Checked, final: list[Checked], scans: dict[float, ResponseScan]) -> None:
    """The chosen robot's targets beside its checked values, and the shipped robot's if another was chosen."""
    from rldt_course.envs.kick_table import load_kick_table

    if chosen.unknowns.toe_corner_radius_m in scans:
        offsets, flags = predicted_band(scans[chosen.unknowns.toe_corner_radius_m], chosen.unknowns)
        print("  predicted scoreable ball offsets with the ball placed by hand (mm): "
              + ", ".join(f"{a:g}-{b:g}" for a, b in _runs(offsets, flags))
              + f" (of {offsets[0]:g}-{offsets[-1]:g} within the scans)", flush=True)
    for line in report_lines(chosen.unknowns, chosen.achieved):
        print(line)
    if chosen.label == "shipped":
        for line in band_lines(load_kick_table()):
            print(line)
    else:
        ship = next(c for c in final if c.label == "shipped")
        print(f"the shipped robot, kicked the same way (checked loss {ship.loss:.4f}):")
        for line in report_lines(ship.unknowns, ship.achieved)[len(RANGES) + 2:]:
            print(line)


def _describe(u: RobotUnknowns) -> str:
    return (f"feet {1000 * u.feet_centre_y_m:+.0f} mm, toe {1000 * u.toe_corner_radius_m:.0f} mm, "
            f"play {1000 * u.swing_lateral_spread:.1f} mm, yaw {u.swing_yaw_spread:.3f} rad")
