"""Compiling the course's inner loops with numba, and where the compiled code is kept.

``njit`` is ``numba.njit`` with an on-disk cache, so a process (a joblib worker, a notebook
kernel, a grading run) loads the machine code instead of compiling it again.  The cache lives in
the user's cache directory (``~/.cache/rldt-course/numba``, or ``NUMBA_CACHE_DIR`` when set), not
next to the sources: the course checkout is never written to, which the autograder's sandbox
enforces.

Inside it, the cache is kept in a folder per version of the compiled sources
(``src-<fingerprint>``, see ``sources_fingerprint``).  numba checks only the file a function is
defined in: a kernel of ``tree_group`` compiled with ``tree_engine``'s kernels inside it would be
loaded as it was after ``tree_engine.py`` changed (an instructor's edit, a ``git pull``), and
run the old code, or crash on arrays of a new shape.  A new fingerprint starts an empty folder
instead; folders not written to for ``STALE_AFTER_DAYS`` days are removed.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import time
from pathlib import Path
from typing import Any

import numba
import numpy as np

PACKAGE_DIR = Path(__file__).resolve().parent
FINGERPRINT_PREFIX = "src-"
STALE_AFTER_DAYS = 14


def sources_fingerprint(package_dir: Path = PACKAGE_DIR) -> str:
    """A digest of the sources numba compiles: this module and every module of the package that uses it.

    Their contents, not their dates (a copy or a link of the same sources has the same fingerprint, which
    ``grading.compiled_code`` relies on when it hands a grading child a copy of the cache).  Other modules
    (the notebooks' helpers, the envs, the grader) do not enter it: editing them keeps the compiled code.
    """
    digest = hashlib.sha256()
    for path in sorted(Path(package_dir).rglob("*.py")):
        text = path.read_bytes()
        if path.name == "jit.py" and path.parent == Path(package_dir) or b"from rldt_course.jit import" in text:
            digest.update(path.relative_to(package_dir).as_posix().encode() + b"\0" + text + b"\0")
    return digest.hexdigest()[:16]


def _remove_stale_folders(base: Path, keep: Path, everything: bool = False) -> None:
    """Remove the fingerprint folders under ``base`` other than ``keep`` not written to for STALE_AFTER_DAYS
    (``everything``: every folder so old, as in the course's own cache folder, where numba's folders of versions
    before the fingerprints are too; a folder the user chose may hold other projects' caches)."""
    cutoff = time.time() - STALE_AFTER_DAYS * 86400
    try:
        for folder in base.glob("*" if everything else FINGERPRINT_PREFIX + "*"):
            if folder != keep and folder.is_dir() and folder.stat().st_mtime < cutoff:
                shutil.rmtree(folder, ignore_errors=True)
    except OSError:  # (a cache that cannot be tidied is still a cache)
        pass


def _cache_folder() -> str:
    """``NUMBA_CACHE_DIR`` (else ``~/.cache/rldt-course/numba``) / ``src-<fingerprint of the sources>``."""
    chosen = numba.config.CACHE_DIR  # (NUMBA_CACHE_DIR)
    name = FINGERPRINT_PREFIX + sources_fingerprint()
    if chosen and Path(chosen).name == name:  # (this module imported again: the folder is set already)
        return chosen
    base = Path(chosen or os.path.join(os.path.expanduser("~"), ".cache", "rldt-course", "numba"))
    folder = base / name
    if not folder.is_dir():  # a first use of these sources: the time to tidy the others
        _remove_stale_folders(base, folder, everything=not chosen)
    return str(folder)


# Set before any kernel is defined: numba reads it when a function with cache=True is decorated.
numba.config.CACHE_DIR = _cache_folder()

njit = functools.partial(numba.njit, cache=True, nogil=True)
# For kernels that allocate nothing (views of their arguments are fine: the caller holds those arrays): compiled
# without numba's reference counting (``_nrt=False``), which takes and drops a count on each array argument at
# every call (made for an array numpy allocated: some 40 ns an argument).  The kernels they call are compiled
# with the same flag, so they must allocate nothing either: numba refuses to compile one that does.
leaf_njit = functools.partial(numba.njit, cache=True, nogil=True, _nrt=False)


def entry_point(dispatcher: Any, arguments: tuple) -> Any:
    """The compiled code that ``dispatcher`` runs for arguments of exactly these types, to be called directly.

    Calling a numba dispatcher types every argument and looks the types up among its compiled versions: a
    couple of microseconds for a call taking compiled views (``tree_group``), as much as the Python around
    it.  The code found once can be called directly by a caller that always passes arguments of these very
    types (the same kinds of views and arrays, Python ints, floats and bools, tuples of the same lengths): it
    converts each argument to its type without checking it.  Returns the dispatcher itself when it has no
    version of exactly these types, or compiles nothing (NUMBA_DISABLE_JIT).
    """
    overloads = getattr(dispatcher, "overloads", None)
    if overloads is None:
        return dispatcher
    compiled = overloads.get(tuple(_argument_type(dispatcher, argument) for argument in arguments))
    return dispatcher if compiled is None else compiled.entry_point


# The numba type of each kind of array met so far (see _argument_type).
_ARRAY_TYPES: dict[tuple, Any] = {}


def _argument_type(dispatcher: Any, argument: Any) -> Any:
    """``dispatcher.typeof_pyval(argument)``, remembered for arrays.

    numba types an array by its dtype, its number of dimensions, its layout (C, F or neither),
    whether it is writeable and whether it is aligned, and nothing else: arrays alike in these
    are of one type.  Typing one afresh takes some 7 us, which made a caller that finds the code
    for ten arrays again (``kept_routing``, after its tree was laid out anew) pay 70 us each time.
    """
    if type(argument) is not np.ndarray:
        return dispatcher.typeof_pyval(argument)
    flags = argument.flags
    key = (argument.dtype, argument.ndim, flags.c_contiguous, flags.f_contiguous, flags.writeable, flags.aligned)
    found = _ARRAY_TYPES.get(key)
    if found is None:
        found = _ARRAY_TYPES[key] = dispatcher.typeof_pyval(argument)
    return found
