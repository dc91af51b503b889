"""The trust boundary: the parent's side of a grading child (``rldt_course.grading.child``).

The grader never imports a submission.  For each exercise it starts one child process that
imports the student's module from a temporary copy of the submission and answers requests with
plain data; the parent compares the answers with the reference and scores them.  ``StudentModule``
is the parent's handle on that child, and what a graded test receives as ``ex``:

- ``ex.state_values(q)`` calls the student's function in the child and returns its result,
  decoded (``rldt_course.grading.data``);
- ``ex.run(child_side, *args)`` runs ``child_side(student_module, *args)`` in the child, for a
  test that has to drive the student's objects there (an agent learning, an RNG being drawn);
  ``child_side`` must be a module-level function of the graded test module;
- an exception the student's code raised comes back as ``StudentError`` (or
  ``NotImplementedError`` for a stub), a hang as ``ExerciseTimeout``, a breach of the exercise's
  rules as ``ReferenceUseError``.

The child runs with a wall-clock kill from here (per test, per exercise and for the import), a
memory cap, a file-size cap and a CPU cap (``resource.setrlimit``), in a working folder outside
the course checkout, with the checkout off its ``sys.path`` and out of its reach for writing:
as the user ``nobody`` when the grader is root and ``nobody`` can run the interpreter (as on
Gradescope), else in a private mount namespace where the checkout is read-only (root elsewhere,
e.g. CI), else (an ordinary user grading their own copy) by the signature check alone: the
checkout's files are signed before and after every child, and a change scores the exercise 0.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import selectors
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from rldt_course.grading import compiled_code
from rldt_course.grading import data as plain
from rldt_course.grading.policy import Exercise, check_source

HEADER = struct.Struct("!Q")
PACKAGE_DIR = Path(__file__).resolve().parent.parent  # rldt_course/
COURSE_ROOT = PACKAGE_DIR.parent
CHILD_SCRIPT = Path(__file__).resolve().parent / "child.py"
NOBODY = "nobody"


# ------------------------------------------------------------------------------------------------
# What can go wrong, as the tests see it
# ------------------------------------------------------------------------------------------------
class ExerciseImportError(ImportError):
    """An exercise module that could not be imported (a syntax error, a failing import, ...)."""


class ExerciseNotFoundError(ExerciseImportError):
    """An exercise module missing from the implementation's folder (e.g. not in a submission)."""


class ExerciseTimeout(BaseException):
    """The student's code ran past its time.

    A ``BaseException`` so that neither a test's ``except Exception`` nor hypothesis' example
    search swallows it: the test stops and the next one runs.
    """


class ReferenceUseError(BaseException):
    """The submission used what its exercise does not allow (``str()`` is the one-line reason).

    A ``BaseException`` for the same reason as ``ExerciseTimeout``; the whole exercise scores 0.
    """


class StudentError(Exception):
    """An exception the student's code raised in the child: its type name, message and place."""

    def __init__(self, type_name: str, message: str, where: str = ""):
        self.type_name, self.message, self.where = type_name, message, where
        super().__init__(f"{type_name}: {message}{where}")


class StudentCrash(Exception):
    """The child died or sent something that is not an answer (killed, out of memory, a flood)."""


# ------------------------------------------------------------------------------------------------
# Limits
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Limits:
    """How much a submission may take, per exercise.

    Attributes
    ----------
    test_seconds : float
        Wall-clock time of one graded test's calls into the child.
    import_seconds : float
        Time to start the child and import the student's module.
    exercise_seconds : float
        Wall-clock time all of an exercise's children may take together; after that its
        remaining tests fail at once.
    memory_bytes : int
        Address-space cap of the child (``RLIMIT_AS``).
    output_bytes : int
        Largest answer the parent reads; a bigger one ends the child.
    file_bytes : int
        Largest file the child may write (``RLIMIT_FSIZE``; its log is one).
    """

    test_seconds: float = 20.0
    import_seconds: float = 30.0
    exercise_seconds: float = 90.0
    memory_bytes: int = 4 * 1024**3
    output_bytes: int = 64 * 1024**2
    file_bytes: int = 16 * 1024**2


# ------------------------------------------------------------------------------------------------
# The checkout's signature
# ------------------------------------------------------------------------------------------------
# What a submission could change to fool a later run: the package, the graded tests, the
# solutions, and the files pytest reads its configuration and plugins from.
SIGNED_FOLDERS = ("rldt_course", "tests/exercises", "solutions", "exercises")
SIGNED_FILES = ("conftest.py", "tests/conftest.py", "pyproject.toml", "pytest.ini", "setup.cfg", "tox.ini")


def checkout_signature(root: Path = COURSE_ROOT, exclude: Sequence[Path] = ()) -> dict[str, tuple[int, int]]:
    """``relative path -> (size, mtime_ns)`` of every file a submission must not change.

    Cheap enough to take around every child (a stat per file); a write, a new file (a conftest
    dropped into ``tests/exercises``) or a removed one all show.  ``exclude`` are folders left
    out (the submission itself, when it lives in the checkout: the student may keep editing it).
    """
    signature = {}
    excluded = {os.path.realpath(p) for p in exclude}
    for name in SIGNED_FILES:
        try:
            status = os.lstat(Path(root) / name)
        except OSError:
            continue
        signature[name] = (status.st_size, status.st_mtime_ns)
    for folder in SIGNED_FOLDERS:
        base = Path(root) / folder
        if not base.is_dir() or os.path.realpath(base) in excluded:
            continue
        for directory, subdirectories, files in os.walk(base):
            subdirectories[:] = [d for d in subdirectories if d != "__pycache__"
                                 and os.path.realpath(os.path.join(directory, d)) not in excluded]
            for name in files:
                path = os.path.join(directory, name)
                try:
                    status = os.lstat(path)
                except OSError:
                    continue
                signature[os.path.relpath(path, root)] = (status.st_size, status.st_mtime_ns)
    return signature


class CheckoutWatch:
    """The checkout's signature, shared by the exercises of a run: ``changes()`` since the last look."""

    def __init__(self, root: Path = COURSE_ROOT, exclude: Sequence[Path] = ()):
        self.root, self.exclude = Path(root), list(exclude)
        self.signature = checkout_signature(self.root, self.exclude)

    def changes(self) -> list[str]:
        after = checkout_signature(self.root, self.exclude)
        changes = signature_changes(self.signature, after)
        self.signature = after
        return changes


def signature_changes(before: dict, after: dict) -> list[str]:
    """What differs between two signatures, e.g. ``["tests/exercises/conftest.py (new)"]``."""
    changes = [f"{p} (new)" for p in sorted(set(after) - set(before))]
    changes += [f"{p} (removed)" for p in sorted(set(before) - set(after))]
    changes += [f"{p} (changed)" for p in sorted(set(before) & set(after)) if before[p] != after[p]]
    return changes


# ------------------------------------------------------------------------------------------------
# How the child is kept from the checkout
# ------------------------------------------------------------------------------------------------
@lru_cache(maxsize=1)
def isolation_mode() -> str:
    """``"nobody"``, ``"read-only mount"`` or ``"signature only"`` (see the module's docstring).

    The override ``RLDT_GRADER_ISOLATION`` (one of those names) is for tests of each mode.
    """
    wanted = os.environ.get("RLDT_GRADER_ISOLATION")
    if wanted:
        return wanted
    if os.geteuid() != 0:
        return "signature only"
    if _nobody_can_run_python():
        return "nobody"
    if _read_only_mount_works():
        return "read-only mount"
    return "signature only"


def _nobody_ids() -> tuple[int, int] | None:
    try:
        import pwd

        entry = pwd.getpwnam(NOBODY)
    except (ImportError, KeyError):
        return None
    return entry.pw_uid, entry.pw_gid


def _nobody_can_run_python() -> bool:
    ids = _nobody_ids()
    if ids is None:
        return False
    try:
        probe = subprocess.run([sys.executable, "-E", "-s", "-c", "import numpy"], user=ids[0], group=ids[1],
                               extra_groups=[], capture_output=True, timeout=60, cwd="/")
    except (OSError, subprocess.SubprocessError):
        return False
    return probe.returncode == 0


def _read_only_wrapper(paths: Sequence[Path]) -> list[str] | None:
    unshare = shutil.which("unshare")
    if unshare is None:
        return None
    script = 'for p in "$@"; do [ "$p" = "--" ] && break; mount --bind "$p" "$p" && mount -o remount,bind,ro "$p" || exit 97; shift; done; shift; exec "$@"'
    return [unshare, "--mount", "--propagation", "private", "sh", "-c", script, "sh", *map(str, paths), "--"]


def _read_only_mount_works() -> bool:
    with tempfile.TemporaryDirectory(prefix="rldt-probe-") as folder:
        wrapper = _read_only_wrapper([Path(folder)])
        if wrapper is None:
            return False
        try:
            probe = subprocess.run([*wrapper, sys.executable, "-E", "-s", "-c",
                                    f"open({os.path.join(folder, 'x')!r}, 'w')"], capture_output=True, timeout=60)
        except (OSError, subprocess.SubprocessError):
            return False
        # The write must fail (read-only), and the wrapper itself must have worked (not 97).
        return probe.returncode == 1 and b"Read-only file system" in probe.stderr


# ------------------------------------------------------------------------------------------------
# The child process
# ------------------------------------------------------------------------------------------------
class _Process:
    """One running child: its pipes, its folder and its deadline bookkeeping."""

    def __init__(self, settings: dict, limits: Limits, folder: Path, protect: Sequence[Path],
                 extra_environment: dict[str, str] | None = None):
        self.limits = limits
        self.folder = folder
        self.log_file = Path(settings["log_file"])
        mode = isolation_mode()
        command = [sys.executable, "-E", "-s", "-B", str(CHILD_SCRIPT)]
        kwargs: dict = {}
        if mode == "nobody":
            uid, gid = _nobody_ids()
            kwargs.update(user=uid, group=gid, extra_groups=[])
        elif mode == "read-only mount":
            command = [*(_read_only_wrapper(protect) or []), *command]
        environment = {
            "PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": str(folder / "work"), "LANG": "C.UTF-8",
            "MPLBACKEND": "Agg", "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
            "PYTHONHASHSEED": "0", "TMPDIR": str(folder / "work"),
            **(extra_environment or {}),
        }
        self.process = subprocess.Popen(
            command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=environment,
            cwd=str(folder / "work"), start_new_session=True, preexec_fn=_limit(limits), **kwargs,
        )
        self.process.stdin.write(json.dumps(settings).encode() + b"\n")
        self.process.stdin.flush()
        self.selector = selectors.DefaultSelector()
        self.selector.register(self.process.stdout, selectors.EVENT_READ)

    def request(self, message: tuple) -> None:
        body = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
        try:
            self.process.stdin.write(HEADER.pack(len(body)) + body)
            self.process.stdin.flush()
        except (BrokenPipeError, OSError):
            pass  # the child died; read() says how

    def read(self, deadline: float) -> dict:
        """The child's next message; raises TimeoutError at the deadline, StudentCrash if it died."""
        header = self._read_exactly(HEADER.size, deadline)
        size = HEADER.unpack(header)[0]
        if size > self.limits.output_bytes:
            raise StudentCrash(f"the answer is {size / 1e6:.0f} MB, more than the grader reads "
                               f"({self.limits.output_bytes / 1e6:.0f} MB): return less")
        body = self._read_exactly(size, deadline)
        try:
            message = json.loads(body)
        except (ValueError, RecursionError):
            raise StudentCrash("the child sent something that is not an answer") from None
        if not isinstance(message, dict) or not isinstance(message.get("kind"), str):
            raise StudentCrash("the child sent something that is not an answer")
        if "value" in message:
            message["value_text"] = body  # decoded by the caller, with the size already checked
        return message

    def _read_exactly(self, size: int, deadline: float) -> bytes:
        chunks, missing = [], size
        stream = self.process.stdout
        while missing:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError
            if not self.selector.select(timeout=left):
                continue
            chunk = os.read(stream.fileno(), min(missing, 1 << 20))
            if not chunk:
                raise StudentCrash(self._death())
            chunks.append(chunk)
            missing -= len(chunk)
        return b"".join(chunks)

    def _death(self) -> str:
        try:
            code = self.process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            code = None
        if code is not None and code < 0:
            name = signal.Signals(-code).name
            how = {"SIGKILL": "was killed (out of memory?)", "SIGXCPU": "used up its CPU time",
                   "SIGXFSZ": "wrote a file larger than allowed", "SIGSEGV": "crashed (segmentation fault)"}
            cause = how.get(name, f"ended by {name}")
        else:
            cause = f"exited with status {code}"
        tail = self.log_tail()
        return f"the submission's process {cause}" + (f"; its last output: {tail}" if tail else "")

    def log_tail(self, size: int = 600) -> str:
        try:
            with open(self.log_file, "rb") as log:
                log.seek(max(0, self.log_file.stat().st_size - size))
                text = log.read().decode("utf-8", errors="replace")
        except OSError:
            return ""
        return " / ".join(line.strip() for line in text.strip().splitlines()[-4:])

    def close(self) -> None:
        try:
            self.process.stdin.close()
        except OSError:
            pass
        try:
            self.process.wait(timeout=2)
        except subprocess.TimeoutExpired:
            pass
        self.kill()

    def kill(self) -> None:
        if self.process.poll() is None:
            try:
                os.killpg(self.process.pid, signal.SIGKILL)  # its whole session: forks too
            except (ProcessLookupError, PermissionError):
                self.process.kill()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
        self.selector.close()
        for stream in (self.process.stdout, self.process.stdin):
            try:
                stream.close()
            except OSError:
                pass


def _limit(limits: Limits) -> Callable[[], None]:
    def apply() -> None:
        import resource

        cpu = int(limits.exercise_seconds + limits.import_seconds) + 10
        for which, value in ((resource.RLIMIT_AS, limits.memory_bytes), (resource.RLIMIT_FSIZE, limits.file_bytes),
                             (resource.RLIMIT_CORE, 0), (resource.RLIMIT_CPU, cpu)):
            resource.setrlimit(which, (value, value))

    return apply


# ------------------------------------------------------------------------------------------------
# The handle a graded test uses
# ------------------------------------------------------------------------------------------------
class StudentModule:
    """The parent's handle on a student's exercise module in a child process (``ex`` in the tests).

    Parameters
    ----------
    exercise : Exercise
        What is graded and what it may use.
    submission : Path
        The folder of the student's exercise modules (copied; never imported here).
    test_module : Path
        The graded test file, whose module-level functions ``run`` may execute in the child.
    limits : Limits
    protected : sequence of Path
        Folders the child must not change (the course checkout).
    """

    def __init__(self, exercise: Exercise, submission: Path, test_module: Path, limits: Limits = Limits(),
                 protected: Sequence[Path] = (), extra_paths: Sequence[Path] = (), watch: CheckoutWatch | None = None):
        self.exercise = exercise
        self.submission = Path(submission)
        self.test_module = Path(test_module).resolve()
        self.limits = limits
        scratch = Path(tempfile.gettempdir()).resolve()  # where the children's own folders go: never read-only
        self.protected = [p for p in (Path(p).resolve() for p in protected) if not scratch.is_relative_to(p)]
        self.protected = self.protected or [COURSE_ROOT]
        self.extra_paths = [Path(p).resolve() for p in extra_paths]
        self.used_seconds = 0.0
        self._test_seconds = limits.test_seconds
        self._test_used = 0.0
        self._process: _Process | None = None
        self._starting: _Process | None = None  # started, its import not yet confirmed
        self._folder: Path | None = None
        self._final: BaseException | None = None  # once set, every later request fails with it
        self.problems = check_source(exercise, self.submission)
        if self.problems:
            self._final = ReferenceUseError(self.problems[0])
        self.watch = watch if watch is not None else CheckoutWatch(self.protected[0], [self.submission])

    def __repr__(self) -> str:
        return f"<the student's {self.exercise.name}>"

    # --- the tests' interface -----------------------------------------------------------------
    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        return _Remote(self, name)

    def run(self, child_side: Callable, *args, **kwargs):
        """``child_side(student_module, *args, **kwargs)`` in the child; its result as plain data."""
        module_path = Path(child_side.__code__.co_filename).resolve()
        return self._ask(("run", (str(module_path), child_side.__qualname__), args, kwargs))

    def start_test(self, seconds: float | None = None) -> None:
        """Start the clock of one graded test (the plugin calls it before each test).

        The test's calls into the child may take ``seconds`` (default ``limits.test_seconds``)
        together; the time the test spends computing the reference here does not count.
        """
        self._test_seconds = self.limits.test_seconds if seconds is None else seconds
        self._test_used = 0.0

    def close(self) -> None:
        """End the child and check the checkout is as it was."""
        if self._process is not None:
            self._process.close()
            self._process = None
        if self._starting is not None:
            self._starting.kill()
            self._starting = None
        self._check_checkout()
        if self._folder is not None:
            shutil.rmtree(self._folder, ignore_errors=True)
            self._folder = None

    def _fresh_final(self) -> BaseException:
        """A new exception like the stored one: re-raising one object would grow its traceback test by test."""
        final = self._final
        fresh = type(final)(*final.args) if not isinstance(final, StudentError) else final
        return fresh

    @property
    def disqualified(self) -> str | None:
        """The one-line reason the exercise scores 0, when the submission broke its rules."""
        return str(self._final) if isinstance(self._final, ReferenceUseError) else None

    # --- talking to the child -----------------------------------------------------------------
    def _ask(self, message: tuple):
        if self._final is not None:
            raise self._fresh_final() from None
        self._ensure_child()
        process = self._process
        started = time.monotonic()
        budget_end = started + max(0.0, self.limits.exercise_seconds - self.used_seconds)
        test_end = started + max(0.0, self._test_seconds - self._test_used)
        process.request(message)
        try:
            answer = process.read(min(test_end, budget_end))
        except TimeoutError:
            self._end_child()
            if budget_end < test_end:
                self._final = ExerciseTimeout(
                    f"timed out: the exercise's {self.limits.exercise_seconds:g} s were used up")
                raise self._fresh_final() from None
            raise ExerciseTimeout(f"timed out after {self._test_seconds:g} s") from None
        except StudentCrash:
            self._end_child()
            raise
        finally:
            elapsed = time.monotonic() - started
            self.used_seconds += elapsed
            self._test_used += elapsed
        return self._answer(answer)

    def _answer(self, answer: dict):
        kind = answer["kind"]
        if kind == "ok":
            try:
                return plain.decode_answer(answer["value_text"])
            except plain.DecodingError as error:
                raise StudentCrash(f"the answer could not be read: {error}") from None
        if kind == "raised":
            message = str(answer.get("message", ""))[:1000]
            if answer.get("not_done"):
                raise NotImplementedError(message)
            raise StudentError(str(answer.get("type", "Exception"))[:100], message, str(answer.get("where", ""))[:200])
        if kind == "unsendable":
            raise StudentCrash(f"the answer could not be sent back: {str(answer.get('message', ''))[:300]}")
        if kind == "violation":
            self._end_child()
            self._final = ReferenceUseError(str(answer.get("reason", "broke the exercise's rules"))[:300])
            raise self._fresh_final() from None
        self._end_child()
        raise StudentCrash(f"the child sent an unexpected {kind!r} message")

    def start(self) -> None:
        """Start the child now (it imports the student's module while other exercises are graded)."""
        if self._final is None and self._process is None and self._starting is None:
            try:
                self._starting = self._spawn()
            except OSError as error:
                self._final = StudentCrash(f"the grader could not start a child process: {error}")

    @property
    def importing(self) -> bool:
        """True while the child is started and its import not yet settled (``poll`` settles it)."""
        return self._starting is not None

    def poll(self) -> None:
        """Settle a started child's import when it answered or ran out of time, without waiting."""
        process = self._starting
        if process is None:
            return
        overdue = time.monotonic() >= process.started + self.limits.import_seconds
        if overdue or process.selector.select(timeout=0):
            try:
                self._ensure_child()
            except BaseException:  # noqa: BLE001 - kept in self._final, raised at the exercise's first test
                pass

    def _spawn(self) -> _Process:
        if self._folder is None:
            self._folder = _prepare_folder(self.submission)
        settings = {
            "submission_dir": str(self._folder / "submission"),
            "work_dir": str(self._folder / "work"),
            "log_file": str(self._folder / "work" / "output.log"),
            "module": self.exercise.name,
            "protected_dirs": [str(p) for p in self.protected],
            "solutions_dirs": [str(p / "solutions") for p in self.protected] + [str(COURSE_ROOT / "solutions")],
            "package_dir": str(PACKAGE_DIR),
            "trusted_dirs": [str(self.test_module.parent), *map(str, self.extra_paths)],
            "graded_reference": list(self.exercise.graded_reference),
            "preload": sorted(m for m in self.exercise.may_import if m.startswith("rldt_course")),
            "sys_path": _child_sys_path(self._folder, self.test_module.parent, self.extra_paths),
        }
        # The child's own copy of the grader's compiled kernels (compiled_code.py), so it does not
        # spend its time limit compiling them again.
        # Only a speed-up: if it fails, the child compiles the kernels itself.
        try:
            compiled_code.warm_cache()
            owner = _nobody_ids() if isolation_mode() == "nobody" else None
            kernels = compiled_code.seed_child_cache(self._folder / "work", self._folder / "packages" / "rldt_course",
                                                     owner)
        except Exception:  # noqa: BLE001
            kernels = {}
        process = _Process(settings, self.limits, self._folder, self.protected, kernels)
        process.started = time.monotonic()
        return process

    def _ensure_child(self) -> None:
        if self._process is not None:
            return
        if self._starting is None:
            self.start()
            if self._final is not None:
                raise self._fresh_final() from None
        process, self._starting = self._starting, None
        # The import has import_seconds from the child's start (it may have started early).
        deadline = min(process.started + self.limits.import_seconds,
                       time.monotonic() + max(0.0, self.limits.exercise_seconds - self.used_seconds))
        waited = time.monotonic()
        try:
            answer = process.read(deadline)
        except TimeoutError:
            process.kill()
            self._final = ExerciseTimeout(f"timed out importing {self.exercise.name}.py (more than "
                                          f"{self.limits.import_seconds:g} s): look for a loop or sleep at module level")
            raise self._fresh_final() from None
        except StudentCrash as error:
            process.kill()
            self._final = ExerciseImportError(f"{self.exercise.name}.py could not be imported: {error}")
            raise self._fresh_final() from None
        finally:
            self.used_seconds += time.monotonic() - waited
        if answer["kind"] == "ready":
            self._process = process
            return
        process.kill()
        self._check_checkout()
        if answer["kind"] == "violation":
            self._final = ReferenceUseError(str(answer.get("reason", "broke the exercise's rules"))[:300])
        elif answer.get("missing"):
            self._final = ExerciseNotFoundError(str(answer.get("message"))[:500])
        else:
            self._final = ExerciseImportError(str(answer.get("message"))[:1000])
        raise self._fresh_final() from None

    def _end_child(self) -> None:
        if self._process is not None:
            self._process.kill()
            self._process = None
        self._check_checkout()

    def _check_checkout(self) -> None:
        changes = self.watch.changes()
        if changes:
            self._final = ReferenceUseError(f"the submission changed the course checkout: {', '.join(changes[:3])}"
                                            + (f" and {len(changes) - 3} more" if len(changes) > 3 else ""))


class _Remote:
    """``ex.name``: calling it calls the student's ``name`` in the child; ``ex.name.attr`` nests."""

    def __init__(self, owner: StudentModule, path: str):
        self._owner, self._path = owner, path

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        return _Remote(self._owner, f"{self._path}.{name}")

    def __call__(self, *args, **kwargs):
        return self._owner._ask(("call", self._path, args, kwargs))

    def __repr__(self) -> str:
        return f"<the student's {self._path} in {self._owner.exercise.name}>"


def _prepare_folder(submission: Path, max_bytes: int = 50 * 1024**2) -> Path:
    """A private folder with a copy of the submission's Python files and an empty working folder."""
    folder = Path(tempfile.mkdtemp(prefix="rldt-grade-"))
    copy, work = folder / "submission", folder / "work"
    copy.mkdir()
    work.mkdir()
    total = 0
    if Path(submission).is_dir():
        for path in sorted(Path(submission).iterdir()):
            if path.is_symlink() or not path.is_file() or path.suffix != ".py":
                continue  # links could point into the checkout; only modules are graded
            total += path.stat().st_size
            if total > max_bytes:
                break
            shutil.copyfile(path, copy / path.name)
    if isolation_mode() == "nobody":
        uid, gid = _nobody_ids()
        for path in (folder, copy, work, *copy.iterdir()):
            os.chown(path, uid, gid)
    return folder


def _child_sys_path(folder: Path, tests_dir: Path, extra: Sequence[Path]) -> list[str]:
    """The child's import path: the standard library and site-packages, a folder holding only a
    link to ``rldt_course`` (so the checkout itself, with ``solutions/``, is not importable), and
    the graded tests' folder (for their helpers)."""
    link_dir = folder / "packages"
    link_dir.mkdir(exist_ok=True)
    link = link_dir / "rldt_course"
    if not link.exists():
        link.symlink_to(PACKAGE_DIR, target_is_directory=True)
    paths = [str(link_dir), str(tests_dir), *map(str, extra)]
    # The interpreter's own folders stay even where they lie inside the checkout: `make` puts the
    # virtual environment in `.venv/` there, and its site-packages hold only installed libraries.
    environments = {os.path.realpath(prefix) for prefix in (sys.prefix, sys.exec_prefix, sys.base_prefix)}
    for entry in sys.path:
        resolved = os.path.realpath(entry) if entry else ""
        library = any(resolved.startswith(prefix + os.sep) for prefix in environments)
        in_checkout = resolved in (str(COURSE_ROOT), str(tests_dir)) or resolved.startswith(str(COURSE_ROOT) + os.sep)
        if not entry or (in_checkout and not library):
            continue  # the checkout (and its tests) only through the entries above
        if entry.endswith(".zip") or "site-packages" in entry or "dist-packages" in entry or "python3" in entry:
            paths.append(entry)
    return list(dict.fromkeys(paths))


def submission_digest(folder: Path) -> str:
    """A short hash of a submission's modules (for logs)."""
    digest = hashlib.sha256()
    for path in sorted(Path(folder).glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:12]
