"""``python -m rldt_course.grading generate | check | autograder``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from rldt_course.grading.markers import EXERCISES_DIR, SOLUTIONS_DIR, MarkerError, check, generate


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m rldt_course.grading",
        description="Generate the students' exercises/ from solutions/, or check that they are up to date.",
    )
    parser.add_argument("command", choices=["generate", "check"])
    parser.add_argument("--solutions", type=Path, default=SOLUTIONS_DIR, help="folder of solution modules")
    parser.add_argument("--exercises", type=Path, default=EXERCISES_DIR, help="folder to write / check")
    args = parser.parse_args(argv)
    try:
        if args.command == "generate":
            for path in generate(args.solutions, args.exercises):
                print(f"wrote {path}")
            return 0
        problems = check(args.solutions, args.exercises)
    except (MarkerError, FileNotFoundError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if problems:
        for problem in problems:
            print(problem, file=sys.stderr)
        print("exercises/ is out of date: run `python -m rldt_course.grading generate`", file=sys.stderr)
        return 1
    print("exercises/ is up to date with solutions/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
