"""The exercises' tiered hints, revealed one at a time.

Each solution block may carry hints in tiers (``### HINT 1: ...``, ``### HINT 2: ...`` above
``### BEGIN SOLUTION``): the first says what idea to use, the next how to organise the code,
the last comes close to the code without writing it.  They are not in the exercise files;
``python -m rldt_course.grading generate`` writes them to ``exercises/hints.json``, and ::

    from rldt_course.grading import hint
    hint("ex01_value_iteration.value_iteration")      # hint 1 of 3; call again for hint 2
    hint("ex01_value_iteration.value_iteration", 3)   # a given tier

prints (and returns) one tier at a time, so a student takes only as much help as needed.
"""

from __future__ import annotations

import json
from pathlib import Path

from rldt_course.grading.markers import EXERCISES_DIR, HINTS_FILE, SOLUTIONS_DIR, make_hints

_revealed: dict[str, int] = {}  # name -> the highest tier shown in this session


def all_hints(folder: Path | None = None) -> dict[str, list[str]]:
    """Every hint: from ``folder/hints.json`` (default ``exercises/``), else from ``solutions/``."""
    path = Path(folder if folder is not None else EXERCISES_DIR) / HINTS_FILE
    if path.is_file():
        return json.loads(path.read_text(encoding="utf-8"))
    hints: dict[str, list[str]] = {}
    for solution in sorted(SOLUTIONS_DIR.glob("ex*.py")):
        hints.update(make_hints(solution.read_text(encoding="utf-8"), solution.name))
    if not hints:
        raise FileNotFoundError(f"no {HINTS_FILE} in {path.parent}: regenerate the exercises "
                                "(`python -m rldt_course.grading generate`) or pass the folder of your copy")
    return hints


def hint(name: str, tier: int | None = None, folder: Path | None = None, show: bool = True) -> str:
    """Reveal the next hint (or hint ``tier``) of ``name``, e.g. ``"ex03_c45_tree.grow_tree"``.

    Parameters
    ----------
    name : str
        ``"<exercise module>.<function>"`` (``"<module>.<Class>.<method>"`` for a method), as the
        ``NotImplementedError`` of the unwritten function says.
    tier : int, optional
        Which hint, from 1; by default the one after the last shown in this session.
    folder : Path, optional
        The folder holding ``hints.json`` (default ``exercises/``).
    show : bool
        Print it (as well as return it).

    Returns
    -------
    str
        ``"hint k of n: ..."``.

    Raises
    ------
    KeyError
        For a name with no hints; the message lists the names that have some.
    """
    hints = all_hints(folder)
    if name not in hints:
        module = name.split(".")[0]
        known = sorted(k for k in hints if k.startswith(module + ".")) or sorted(hints)
        raise KeyError(f"no hints for {name!r}: try one of {', '.join(known)}")
    tiers = hints[name]
    if tier is None:
        tier = min(_revealed.get(name, 0) + 1, len(tiers))
    if not 1 <= tier <= len(tiers):
        raise ValueError(f"{name} has hints 1 to {len(tiers)}, not {tier}")
    _revealed[name] = max(_revealed.get(name, 0), tier)
    more = f" (call again for hint {tier + 1})" if tier < len(tiers) else " (the last one)"
    text = f"hint {tier} of {len(tiers)}{more}: {tiers[tier - 1]}"
    if show:
        print(text)
    return text
