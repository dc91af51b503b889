"""The operator console: what only a person can do on a real field (section VI).

On the physical robot the paper's authors "manually reset the robots and ball to the correct
positions between each episode", and someone had to watch whether the ball went in.  The
console asks those questions on a terminal (or any input function), waits for the answer, and
asks again, with a hint, when the answer is unclear.  Tests script the answers by passing an
input function or a text stream.

Typing ``stop`` (or ``quit``) at any question raises :class:`OperatorStop`, a
``KeyboardInterrupt``, so the driver takes the same safe path as for Ctrl-C.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TextIO

from rldt_course.nao.interface import FALL, GOAL, MISS, PENALTY_MARK_DISTANCE_M, ROBOT_BEHIND_MARK_M

STOP_WORDS = ("stop", "quit", "q")


class OperatorStop(KeyboardInterrupt):
    """The operator asked to stop: handled like Ctrl-C (safe pose, then the run ends)."""


class OperatorConsole:
    """The person at the field: places robot and ball, says whether the kick scored, confirms falls.

    Parameters
    ----------
    input_fn : callable
        Called with a prompt, returns the operator's answer (``input`` by default).
    output : text stream
        Where questions and hints are written (``sys.stdout`` by default).
    max_attempts : int or None
        How often an unclear answer is asked again before giving up with a ValueError;
        ``None`` asks until the answer is clear (a person at a terminal).
    """

    def __init__(
        self,
        input_fn: Callable[[str], str] = input,
        output: TextIO | None = None,
        max_attempts: int | None = None,
    ) -> None:
        if max_attempts is not None and max_attempts < 1:
            raise ValueError(f"max_attempts={max_attempts} must be at least 1 (or None to ask until answered)")
        self.input_fn = input_fn
        self.output = output if output is not None else sys.stdout
        self.max_attempts = max_attempts

    @classmethod
    def from_stream(cls, answers: TextIO, output: TextIO | None = None, max_attempts: int | None = None) -> "OperatorConsole":
        """A console that reads one answer a line from ``answers`` (scripted runs and tests)."""

        def read(prompt: str) -> str:
            line = answers.readline()
            if not line:
                raise EOFError(f"the operator's answers ran out while asking: {prompt.strip()}")
            return line.rstrip("\n")

        return cls(read, output=output, max_attempts=max_attempts)

    # -- the questions ---------------------------------------------------------------------------

    def place_robot_and_ball(self, ball_offset_mm: float) -> None:
        """Ask the operator to set up the episode (section V) and wait until it is done."""
        side = "left" if ball_offset_mm >= 0 else "right"
        self._say(
            "Set up the penalty kick:\n"
            f"  - the ball on the penalty mark ({PENALTY_MARK_DISTANCE_M} m from the goal line), moved "
            f"{abs(ball_offset_mm):.0f} mm to the {side} (as seen by the robot);\n"
            f"  - the robot facing the goal, the centre of its feet {ROBOT_BEHIND_MARK_M * 100:.0f} cm behind the mark."
        )
        self.wait("Robot and ball in place?")

    def kick_outcome(self, allow_fall: bool = True) -> str:
        """Ask whether the kick scored; returns ``"goal"``, ``"miss"`` or (when allowed) ``"fall"``."""
        choices = {"g": GOAL, "goal": GOAL, "y": GOAL, "yes": GOAL, "m": MISS, "miss": MISS, "n": MISS, "no": MISS}
        prompt = "Did the kick score? [g]oal / [m]iss"
        if allow_fall:
            choices.update({"f": FALL, "fall": FALL, "fell": FALL})
            prompt += " / [f]all (the robot fell)"
        hint = "answer g if the ball crossed the line between the posts and under the bar, m otherwise"
        if allow_fall:
            hint += ", f if the robot fell"
        return self._ask(prompt + ": ", choices, hint=hint)

    def confirm_fall(self) -> bool:
        """The sensors say the robot fell: ask the operator to confirm."""
        answer = self._ask(
            "The robot's sensors say it has fallen. Did it fall? [y/n]: ",
            {"y": True, "yes": True, "n": False, "no": False},
            hint="answer y if the robot is lying down or had to be caught, n if it is still standing",
        )
        return bool(answer)

    def stand_up_fallen_robot(self) -> None:
        """Ask the operator to put a fallen robot back in a crouch on its feet, and wait."""
        self._say(
            "The robot has fallen. Its stiffness is off: set it in a crouch on its own feet "
            "(sitting on its heels, arms at its sides), on the field near the mark."
        )
        self.wait("Is the robot crouching on its feet?")

    def wait(self, question: str) -> None:
        """Wait until the operator presses Enter (``stop`` raises :class:`OperatorStop`)."""
        self._ask(f"{question} (Enter to go on, or type stop): ", {"": True, "ok": True, "y": True, "yes": True},
                  hint="press Enter to go on, or type stop")

    # -- asking ----------------------------------------------------------------------------------

    def _ask(self, prompt: str, choices: dict, hint: str):
        attempt = 0
        while True:
            attempt += 1
            answer = self.input_fn(prompt).strip().lower()
            if answer in STOP_WORDS:
                raise OperatorStop(f"the operator typed {answer!r}")
            if answer in choices:
                return choices[answer]
            if self.max_attempts is not None and attempt >= self.max_attempts:
                raise ValueError(f"no clear answer after {attempt} tries (last: {answer!r}); {hint}")
            self._say(f"Sorry, {answer!r} is not one of the answers: {hint}.")

    def _say(self, text: str) -> None:
        print(text, file=self.output, flush=True)
