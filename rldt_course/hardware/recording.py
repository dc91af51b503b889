"""Recording and dry-run drivers: every command and every episode of a real trial, written down.

A trial on the physical robot (section VI, Fig. 8) is slow and cannot be repeated bit for bit,
so everything it does is kept:

* :class:`CommandLog` writes one JSON line per event, each with a timestamp ``t`` (seconds since
  the epoch): the interface calls (``level: "interface"``), the NAOqi calls the driver sends
  (``level: "naoqi"``), the driver's own events (``level: "driver"``: falls, workspace limits,
  Ctrl-C) and one summary per episode (``level: "episode"``).
* :class:`RecordingRobot` wraps any :class:`~rldt_course.nao.interface.NaoRobot` (the PyBullet
  Nao, the NAOqi driver) and keeps those summaries as :class:`EpisodeRecord` rows in the
  experiment runner's table format, so :func:`episode_log_frame` puts a real trial beside the
  simulator's in Fig. 8.
* :meth:`RecordingRobot.dry_run` runs the NAOqi driver against :class:`DryRunSession`, which
  stands in for the robot: no robot moves, and the log shows every command that would have been
  sent (a rehearsal of the operator's part, and a check that no command passes a limit).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import pandas as pd

from rldt_course.hardware.console import OperatorConsole
from rldt_course.hardware.driver import RESOLUTIONS, NaoqiRobot, _jsonable
from rldt_course.hardware.kinematics import JOINT_LIMITS
from rldt_course.nao.interface import FALL, GOAL, MISS, KickResult, NaoRobot

# The experiment runner's tidy table (issue 4): one row per trial x episode, in this order.
EPISODE_LOG_COLUMNS = ("algorithm", "trial", "episode", "reward", "steps", "outcome", "final_leg_mm", "ball_offset_mm")
TRUNCATED = "truncated"
EPISODE_OUTCOMES = (GOAL, MISS, FALL, TRUNCATED)


@dataclass(frozen=True)
class EpisodeRewards:
    """The penalty kick's rewards (section V): -1 a MOVE, -20 a fall, +20 a goal, -2 a missed kick.

    A MOVE that makes the robot fall is rewarded ``fall`` instead of ``move``.
    """

    move: float = -1.0
    fall: float = -20.0
    goal: float = 20.0
    miss: float = -2.0


@dataclass(frozen=True)
class EpisodeRecord:
    """One row of the experiment runner's table: one episode of one trial."""

    algorithm: str
    trial: int
    episode: int
    reward: float
    steps: int
    outcome: str
    final_leg_mm: float
    ball_offset_mm: float

    def __post_init__(self) -> None:
        if self.outcome not in EPISODE_OUTCOMES:
            raise ValueError(f"outcome {self.outcome!r} must be one of {EPISODE_OUTCOMES}")


def episode_log_frame(records: Iterable[EpisodeRecord | dict]) -> pd.DataFrame:
    """The episodes as the experiment runner's table: exactly :data:`EPISODE_LOG_COLUMNS`, typed."""
    rows = [asdict(r) if isinstance(r, EpisodeRecord) else asdict(EpisodeRecord(**r)) for r in records]
    frame = pd.DataFrame(rows, columns=list(EPISODE_LOG_COLUMNS))
    return frame.astype(
        {"algorithm": str, "trial": int, "episode": int, "reward": float, "steps": int, "outcome": str,
         "final_leg_mm": float, "ball_offset_mm": float}
    )


def write_episode_log(records: Iterable[EpisodeRecord | dict], path: str | Path) -> Path:
    """Write the episodes as CSV in the experiment runner's format; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    episode_log_frame(records).to_csv(path, index=False)
    return path


def read_episode_log(path: str | Path) -> pd.DataFrame:
    """Read an episode table (CSV) or a command log (JSON lines) back as the runner's table."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no episode log at {path}: pass the CSV or JSON-lines file a trial wrote")
    if path.suffix in (".jsonl", ".json"):
        return episode_log_frame(
            {key: record[key] for key in EPISODE_LOG_COLUMNS}
            for record in read_command_log(path) if record.get("level") == "episode"
        )
    frame = pd.read_csv(path)
    if tuple(frame.columns) != EPISODE_LOG_COLUMNS:
        raise ValueError(f"{path} has columns {list(frame.columns)}; an episode log has exactly {list(EPISODE_LOG_COLUMNS)}")
    return episode_log_frame(frame.to_dict("records"))


def read_command_log(path: str | Path) -> list[dict]:
    """The records of a JSON-lines command log, in the order they were written."""
    with open(path, encoding="utf-8") as stream:
        return [json.loads(line) for line in stream if line.strip()]


class CommandLog:
    """A JSON-lines log: one timestamped record a line, kept in memory too.

    Parameters
    ----------
    target : path, text stream or None
        A file to append to (a trial interrupted by a flat battery goes on in the same file), an
        open text stream, or ``None`` to keep the records in memory only.
    clock : callable
        Seconds since the epoch (``time.time``); tests pass a fake clock.
    """

    def __init__(self, target: str | Path | TextIO | None = None, clock: Callable[[], float] = time.time) -> None:
        self.clock = clock
        self.records: list[dict] = []
        self._owned = False
        if target is None or hasattr(target, "write"):
            self._stream = target
        else:
            path = Path(target)
            path.parent.mkdir(parents=True, exist_ok=True)
            self._stream = open(path, "a", encoding="utf-8")
            self._owned = True

    def write(self, record: dict) -> None:
        """Stamp ``record`` with the time and write it as one JSON line."""
        stamped = {"t": float(self.clock()), **_jsonable(record)}
        self.records.append(stamped)
        if self._stream is not None:
            self._stream.write(json.dumps(stamped) + "\n")
            self._stream.flush()

    def close(self) -> None:
        """Close the file this log opened (a stream passed in stays open)."""
        if self._owned and self._stream is not None:
            self._stream.close()
            self._stream = None


class RecordingRobot:
    """A NaoRobot that logs every call and summarises every episode in the runner's table format.

    Parameters
    ----------
    robot : NaoRobot
        The robot to drive (the PyBullet Nao, the NAOqi driver, ...).
    log : CommandLog, path, stream or None
        Where the JSON lines go (a path or stream is wrapped in a CommandLog).
    algorithm, trial : str, int
        The run's labels in the table.
    first_episode : int
        Number of the first episode recorded (to continue a trial after a restart).
    rewards : EpisodeRewards
        The MDP's rewards, to total each episode the way the environment does.
    """

    def __init__(
        self,
        robot: NaoRobot,
        log: CommandLog | str | Path | TextIO | None = None,
        *,
        algorithm: str = "rldt",
        trial: int = 0,
        first_episode: int = 0,
        rewards: EpisodeRewards | None = None,
    ) -> None:
        if not isinstance(robot, NaoRobot):
            raise TypeError(f"robot must implement rldt_course.nao.interface.NaoRobot, got {type(robot).__name__}")
        self.robot = robot
        self.log = log if isinstance(log, CommandLog) else CommandLog(log)
        self.algorithm = algorithm
        self.trial = int(trial)
        self.rewards = rewards if rewards is not None else EpisodeRewards()
        self.episodes: list[EpisodeRecord] = []
        self._next_episode = int(first_episode)
        self._current: dict | None = None

    @classmethod
    def dry_run(
        cls,
        log: CommandLog | str | Path | TextIO | None = None,
        operator: OperatorConsole | None = None,
        **options: Any,
    ) -> "RecordingRobot":
        """The NAOqi driver with no robot: every command it would send is logged, none is sent."""
        command_log = log if isinstance(log, CommandLog) else CommandLog(log)
        driver_options = {key: options.pop(key) for key in ("stance", "camera_resolution") if key in options}
        driver = NaoqiRobot(
            session=DryRunSession(camera_resolution=driver_options.get("camera_resolution", 0)),
            operator=operator,
            command_log=command_log,
            sleep=lambda seconds: None,
            **driver_options,
        )
        return cls(driver, command_log, **options)

    # -- the NaoRobot interface, recorded -------------------------------------------------------

    def reset(self, ball_offset_mm: float, rng: np.random.Generator) -> None:
        self.end_episode()
        self._call("reset", self.robot.reset, ball_offset_mm=float(ball_offset_mm), rng=rng)
        self._current = {
            "episode": self._next_episode, "reward": 0.0, "steps": 0, "outcome": None,
            "ball_offset_mm": float(ball_offset_mm), "final_leg_mm": self.robot.foot_shift_mm(),
        }
        self._next_episode += 1

    def shift_foot(self, direction: int) -> None:
        self._call("shift_foot", self.robot.shift_foot, direction=direction)
        if self._current is not None and self._current["outcome"] is None:
            self._current["steps"] += 1
            self._current["reward"] += self.rewards.move
            self._current["final_leg_mm"] = self.robot.foot_shift_mm()

    def foot_shift_mm(self) -> float:
        return self._call("foot_shift_mm", self.robot.foot_shift_mm)

    def has_fallen(self) -> bool:
        fallen = self._call("has_fallen", self.robot.has_fallen)
        if fallen and self._current is not None and self._current["outcome"] is None and self._current["steps"] > 0:
            # The MOVE just taken made the robot fall: its reward is the fall's, not the move's.
            self._current["outcome"] = FALL
            self._current["reward"] += self.rewards.fall - self.rewards.move
        return fallen

    def kick(self) -> KickResult:
        result = self._call("kick", self.robot.kick)
        if self._current is not None and self._current["outcome"] is None:
            self._current["steps"] += 1
            self._current["outcome"] = result.outcome
            self._current["reward"] += {GOAL: self.rewards.goal, MISS: self.rewards.miss, FALL: self.rewards.fall}[result.outcome]
            self._current["final_leg_mm"] = self.robot.foot_shift_mm()
        return result

    def camera_image(self) -> np.ndarray:
        return self._call("camera_image", self.robot.camera_image)

    def close(self) -> None:
        try:
            self.end_episode()
            self._call("close", self.robot.close)
        finally:
            self.log.close()

    def __getattr__(self, name: str) -> Any:
        # Anything else the wrapped robot offers (a spectator camera, foot_shift_range_mm), unrecorded.
        if name == "robot":
            raise AttributeError(name)
        return getattr(self.robot, name)

    # -- episodes --------------------------------------------------------------------------------

    def end_episode(self) -> EpisodeRecord | None:
        """Close the running episode (``"truncated"`` if it ended without a kick or fall) and log it."""
        if self._current is None:
            return None
        current, self._current = self._current, None
        record = EpisodeRecord(
            algorithm=self.algorithm, trial=self.trial, episode=current["episode"], reward=float(current["reward"]),
            steps=int(current["steps"]), outcome=current["outcome"] or TRUNCATED,
            final_leg_mm=float(current["final_leg_mm"]), ball_offset_mm=current["ball_offset_mm"],
        )
        self.episodes.append(record)
        self.log.write({"level": "episode", **asdict(record)})
        return record

    def episode_log_frame(self) -> pd.DataFrame:
        """The episodes recorded so far, as the experiment runner's table."""
        return episode_log_frame(self.episodes)

    def _call(self, name: str, method: Callable, **arguments: Any) -> Any:
        started = time.perf_counter()
        try:
            result = method(**arguments)
        except BaseException as error:
            self.log.write({"level": "interface", "call": name, "args": _loggable(arguments),
                            "error": f"{type(error).__name__}: {error}"})
            raise
        self.log.write({"level": "interface", "call": name, "args": _loggable(arguments), "result": _loggable(result),
                        "duration_s": time.perf_counter() - started})
        return result


def _loggable(value: Any) -> Any:
    if isinstance(value, dict):
        return {key: _loggable(item) for key, item in value.items() if key != "rng"}
    if isinstance(value, np.ndarray):
        return {"shape": list(value.shape), "dtype": str(value.dtype)}
    if isinstance(value, KickResult):
        return {"outcome": value.outcome}
    return _jsonable(value)


# ---------------------------------------------------------------------------------------------
# The dry-run stand-in for a robot
# ---------------------------------------------------------------------------------------------


class DryRunSession:
    """Stands in for a ``qi.Session`` when there is no robot: nothing moves, answers are plausible.

    The joints report the angles last commanded, the torso stays upright, and the camera shows
    an empty green field; pair it with a :class:`CommandLog` on the driver to see what would be
    sent.
    """

    def __init__(self, camera_resolution: int = 0) -> None:
        self._services = {
            "ALMotion": _DryRunMotion(),
            "ALMemory": _DryRunMemory(),
            "ALVideoDevice": _DryRunVideo(*RESOLUTIONS[camera_resolution]),
        }

    def service(self, name: str) -> Any:
        if name not in self._services:
            raise RuntimeError(f"the dry run has no NAOqi service {name!r} (it has {sorted(self._services)})")
        return self._services[name]


class _DryRunMotion:
    def __init__(self) -> None:
        self.angles = {name: 0.0 for name in JOINT_LIMITS}

    def setFallManagerEnabled(self, enabled: bool) -> None:
        pass

    def stiffnessInterpolation(self, names: Any, stiffness: Any, duration_s: Any) -> None:
        pass

    def killAll(self) -> None:
        pass

    def angleInterpolation(self, names: list, angles: list, times: list, absolute: bool) -> None:
        for name, keys in zip(names, angles):
            self.angles[name] = float(keys[-1])

    def getAngles(self, names: list, use_sensors: bool) -> list[float]:
        return [self.angles[name] for name in names]


class _DryRunMemory:
    def __init__(self) -> None:
        self.data: dict[str, Any] = {}

    def getData(self, key: str) -> Any:
        return self.data.get(key, 0.0)

    def insertData(self, key: str, value: Any) -> None:
        self.data[key] = value


class _DryRunVideo:
    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = width, height

    def subscribeCamera(self, name: str, camera: int, resolution: int, colour_space: int, fps: int) -> str:
        return name

    def getImageRemote(self, handle: str) -> list:
        field = np.zeros((self.height, self.width, 3), dtype=np.uint8)
        field[:] = (40, 120, 40)  # carpet green
        return [self.width, self.height, 3, 11, 0, 0, field.tobytes(), 1]

    def unsubscribe(self, handle: str) -> None:
        pass
