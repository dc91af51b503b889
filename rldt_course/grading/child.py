"""The grading child: the only process that runs a submission's code (one per exercise).

Started by ``rldt_course.grading.sandbox`` as ``python -E -s child.py`` with its limits already
set (memory, file size, CPU, and, where possible, another user or a read-only course checkout).
It

1. takes its settings (one JSON line) and then requests (length-prefixed pickles, written by
   the trusted parent) on stdin;
2. moves its stdout and stderr to a log file, keeping the original stdout as the answer channel,
   so nothing the student prints can pass for an answer's framing;
3. installs an audit hook and guards on the exercise's graded reference functions
   (``rldt_course.grading.policy``): a breach sends one ``violation`` message and ends the
   process at once (``os._exit``), before student code can catch anything;
4. imports the exercise module from its copy of the submission, as the package ``submission``
   (so ``from .ex02_information_gain import ...`` works), and answers ``ready`` or
   ``import_error``;
5. answers each request -- call a function of the student's module, or run a function of a
   graded test module on it -- with the result as plain data (``rldt_course.grading.data``), or
   the exception the student's code raised.

This file imports nothing of the grader at module level except ``data``, so the child's own
code is small enough to read whole.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import os
import pickle
import struct
import sys
import traceback
import types

HEADER = struct.Struct("!Q")
# Audit events that start, replace or signal processes, or watch the interpreter: never the student's to raise.
PROCESS_EVENTS = frozenset({
    "subprocess.Popen", "os.system", "os.exec", "os.spawn", "os.posix_spawn", "os.fork", "os.forkpty", "os.kill",
    "os.killpg", "signal.pthread_kill", "sys.settrace", "sys.setprofile", "sys.addaudithook",
})
# Audit events that change a file system path (their first argument): never inside the checkout.
PATH_EVENTS = frozenset({
    "os.chmod", "os.chown", "os.remove", "os.rename", "os.rmdir", "os.mkdir", "os.symlink", "os.link",
    "os.truncate", "os.utime", "shutil.rmtree", "shutil.copyfile", "shutil.move",
})
WATCHED_EVENTS = frozenset({"import", "open", "exec", "compile"}) | PROCESS_EVENTS | PATH_EVENTS


def _library_prefixes() -> tuple[str, ...]:
    prefixes = {os.path.realpath(p) for p in (sys.prefix, sys.base_prefix, sys.exec_prefix, sys.base_exec_prefix)}
    for path in sys.path:
        if "site-packages" in path or "dist-packages" in path:
            prefixes.add(os.path.realpath(path))
    return tuple(sorted(prefixes))


class Child:
    """The child's state: where things are and how to tell the submission's frames from ours."""

    def __init__(self, settings: dict, channel):
        self.settings = settings
        self.channel = channel
        self.submission_dir = os.path.realpath(settings["submission_dir"])
        self.protected = [os.path.realpath(p) for p in settings["protected_dirs"]]  # never read by the student
        self.solutions = [os.path.realpath(p) for p in settings["solutions_dirs"]]  # never read by anyone here
        self.package_dir = os.path.realpath(settings["package_dir"])  # rldt_course itself
        self.trusted = [os.path.realpath(p) for p in settings["trusted_dirs"]] + [os.path.realpath(__file__)]
        self.libraries = _library_prefixes()
        self.in_trusted_code = False  # formatting a traceback reads source files: not the student's doing
        self.in_hook = False
        self.test_modules: dict[str, types.ModuleType] = {}
        self._real: dict[str, str] = {}  # frame file name -> its real path

    # --- whose frame is it --------------------------------------------------------------------
    def is_submission(self, filename: str) -> bool:
        return filename.startswith(self.submission_dir + os.sep)

    def _is_library(self, filename: str) -> bool:
        if filename.startswith("<"):
            return True  # <frozen importlib._bootstrap>, <string> of a library's exec, ...
        return filename.startswith(self.libraries) and not filename.startswith(self.package_dir)

    def real(self, filename: str) -> str:
        real = self._real.get(filename)
        if real is None:
            real = self._real[filename] = filename if filename.startswith("<") else os.path.realpath(filename)
        return real

    def nearest_caller(self, frame) -> str | None:
        """The file of the nearest frame that is not a library's (numpy, the standard library, ...).

        That frame made the call: the submission (a breach), or ``rldt_course`` / a graded test
        using its own reference (allowed, also when the submission's given code called into it).
        """
        while frame is not None:
            real = self.real(frame.f_code.co_filename)
            if not self._is_library(real):
                return real
            frame = frame.f_back
        return None

    # --- sending ------------------------------------------------------------------------------
    def send(self, message: dict, value_json: str | None = None) -> None:
        text = json.dumps(message, separators=(",", ":"))
        if value_json is not None:
            text = text[:-1] + ',"value":' + value_json + "}"
        body = text.encode("utf-8")
        self.channel.write(HEADER.pack(len(body)) + body)
        self.channel.flush()

    def violation(self, reason: str) -> None:
        try:
            self.send({"kind": "violation", "reason": reason})
        finally:
            os._exit(3)

    # --- the audit hook -----------------------------------------------------------------------
    def audit(self, event: str, args: tuple) -> None:
        if self.in_hook or event not in WATCHED_EVENTS:
            return
        self.in_hook = True
        try:
            self._audit(event, args)
        finally:
            self.in_hook = False

    def _audit(self, event: str, args: tuple) -> None:
        if event == "import":
            name = str(args[0])
            if name == "solutions" or name.startswith("solutions."):
                self.violation(f"the submission imported {name}, the reference solutions")
            return
        caller = sys._getframe(2)  # 0: _audit, 1: audit, 2: the code that caused the event
        if event == "open":
            path = args[0]
            if isinstance(path, int):
                return
            if isinstance(path, bytes):
                path = os.fsdecode(path)
            real = os.path.realpath(os.path.join(os.getcwd(), str(path)))
            if any(real == d or real.startswith(d + os.sep) for d in self.solutions):
                self.violation(f"the submission read {real}, a file of the reference solutions")
            if self.in_trusted_code or not any(real == d or real.startswith(d + os.sep) for d in self.protected):
                return
            mode = str(args[1]) if len(args) > 1 and args[1] is not None else "r"
            writing = any(c in mode for c in "wax+")
            if not writing and _inside_import(caller):
                return  # the import system loading an allowed module (imports are checked on their own)
            who = self.nearest_caller(caller)
            if who is not None and self.is_submission(who):
                if writing:
                    self.violation(f"the submission tried to write {real}, in the course checkout")
                self.violation(f"the submission read {real}, a file of the course's reference")
            return
        if event in PATH_EVENTS:
            paths = [a for a in args[:2] if isinstance(a, (str, bytes, os.PathLike))]
            for path in paths:
                real = os.path.realpath(os.path.join(os.getcwd(), os.fsdecode(path)))
                if any(real == d or real.startswith(d + os.sep) for d in self.protected):
                    self.violation(f"the submission tried to change {real} ({event}), in the course checkout")
            return
        if event in PROCESS_EVENTS:
            who = self.nearest_caller(caller)
            if who is not None and self.is_submission(who):
                self.violation(f"the submission started or signalled a process ({event}), which graded code may not do")
            return
        # exec / compile straight from the submission: code built from strings.
        filename = caller.f_code.co_filename
        if self.is_submission(self.real(filename)):
            self.violation(f"the submission called {event}() on code built at run time, which graded code may not do")

    # --- guards on the graded reference -------------------------------------------------------
    def guard(self, targets: list[str]) -> None:
        originals = {}
        for target in targets:
            module_name, qualified = target.split(":")
            module = importlib.import_module(module_name)
            *owner_path, attribute = qualified.split(".")
            owner = module
            for part in owner_path:
                owner = getattr(owner, part)
            raw = owner.__dict__[attribute] if isinstance(owner, type) else getattr(owner, attribute)
            if isinstance(raw, type):  # a class: its construction and every method it defines
                for name, member in list(vars(raw).items()):
                    if name == "__init__" or not name.startswith("__"):
                        setattr(raw, name, self._guarded(member, f"{target}.{name}" if name != "__init__" else target))
                continue
            guarded = self._guarded(raw, target)
            setattr(owner, attribute, guarded)
            if not owner_path:
                originals[id(raw)] = guarded
        # Other rldt_course modules that imported a guarded function by name get the guard too.
        for name, module in list(sys.modules.items()):
            if name.split(".")[0] != "rldt_course" or module is None:
                continue
            for attribute, value in list(vars(module).items()):
                if id(value) in originals:
                    setattr(module, attribute, originals[id(value)])

    def _guarded(self, raw, target: str):
        if isinstance(raw, (classmethod, staticmethod)):
            return type(raw)(self._guarded(raw.__func__, target))
        if isinstance(raw, (property, type)) or not callable(raw):
            return raw
        child = self
        function = raw

        def guard(*args, **kwargs):
            who = child.nearest_caller(sys._getframe(1))
            if who is not None and child.is_submission(who):
                child.violation(f"the submission called {target.replace(':', '.')}, the graded reference: write it yourself")
            return function(*args, **kwargs)

        guard.__name__ = getattr(raw, "__name__", "guard")
        guard.__qualname__ = getattr(raw, "__qualname__", guard.__name__)
        guard.__doc__ = getattr(raw, "__doc__", None)
        return guard

    # --- the submission -----------------------------------------------------------------------
    def import_submission(self) -> types.ModuleType | None:
        name = self.settings["module"]
        package = types.ModuleType("submission", "the submission's exercise modules")
        package.__path__ = [self.submission_dir]
        package.__package__ = "submission"
        sys.modules["submission"] = package
        path = os.path.join(self.submission_dir, name + ".py")
        if not os.path.isfile(path):
            self.send({"kind": "import_error", "message": f"no exercise module {name}.py in the submission: "
                       "is the file there, with exactly that name?", "missing": True})
            return None
        try:
            return importlib.import_module(f"submission.{name}")
        except SyntaxError as error:
            self.send({"kind": "import_error", "message": f"{name}.py could not be imported: SyntaxError at line "
                       f"{error.lineno}: {error.msg}"})
        except BaseException as error:  # noqa: BLE001 - anything the student's module raises
            self.send({"kind": "import_error", "message": f"{name}.py could not be imported: "
                       f"{type(error).__name__}: {_short(error)}{self.place(error)}"})
        return None

    def place(self, error: BaseException) -> str:
        self.in_trusted_code = True
        try:
            frames = traceback.extract_tb(error.__traceback__, limit=200)
        finally:
            self.in_trusted_code = False
        for frame in reversed(frames):
            if self.is_submission(os.path.realpath(frame.filename)):
                return f" (at {os.path.basename(frame.filename)}, line {frame.lineno})"
        return ""

    def test_function(self, module_path: str, qualified: str):
        module = self.test_modules.get(module_path)
        if module is None:
            self.in_trusted_code = True
            name = "graded_tests_" + os.path.basename(module_path).removesuffix(".py")
            spec = importlib.util.spec_from_file_location(name, module_path)
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module
            try:
                spec.loader.exec_module(module)
            finally:
                self.in_trusted_code = False
            self.test_modules[module_path] = module
        function = module
        for part in qualified.split("."):
            function = getattr(function, part)
        return function

    def serve(self, student: types.ModuleType, requests) -> None:
        from rldt_course.grading.data import EncodingError, encode

        while True:
            header = requests.read(HEADER.size)
            if len(header) < HEADER.size:
                return  # the parent closed the pipe: done
            request = pickle.loads(requests.read(HEADER.unpack(header)[0]))  # from the trusted parent
            kind, target, args, kwargs = request
            try:
                if kind == "call":
                    function = student
                    for part in target.split("."):
                        function = getattr(function, part)
                    value = function(*args, **kwargs)
                else:
                    module_path, qualified = target
                    value = self.test_function(module_path, qualified)(student, *args, **kwargs)
            except BaseException as error:  # noqa: BLE001 - the student's exception, reported as data
                self.send({"kind": "raised", "type": type(error).__name__[:100], "message": _short(error),
                           "not_done": isinstance(error, NotImplementedError), "where": self.place(error)})
                continue
            try:
                value_json = encode(value)
            except (EncodingError, RecursionError, TypeError, ValueError) as error:
                self.send({"kind": "unsendable", "message": f"{str(error)[:400]}: return less, or plain numbers"})
                continue
            self.send({"kind": "ok"}, value_json)


def _inside_import(frame) -> bool:
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False


def _short(error: BaseException, limit: int = 800) -> str:
    try:
        text = str(error)
    except BaseException:  # noqa: BLE001 - a student's __str__ may raise
        text = "<unprintable>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def main(requests) -> None:
    settings = json.loads(requests.readline())
    # The answer channel is the original stdout; fds 1 and 2 now go to a log file.
    channel = os.fdopen(os.dup(1), "wb", buffering=0)
    log = os.open(settings["log_file"], os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600)
    os.dup2(log, 1)
    os.dup2(log, 2)
    os.close(log)
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)  # the student reads nothing from stdin; requests come through a private duplicate
    os.close(null)
    sys.stdin = open(0, "r", closefd=False)
    sys.stdout = open(1, "w", buffering=1, closefd=False)
    sys.stderr = open(2, "w", buffering=1, closefd=False)
    sys.path[:] = settings["sys_path"]
    os.chdir(settings["work_dir"])
    child = Child(settings, channel)
    # The reference modules the exercise guards are imported before the student's code runs.
    child.guard(settings["graded_reference"])
    for module in settings.get("preload", []):
        importlib.import_module(module)
    sys.addaudithook(child.audit)
    student = child.import_submission()
    if student is None:
        return
    child.send({"kind": "ready"})
    child.serve(student, requests)


if __name__ == "__main__":
    main(os.fdopen(os.dup(0), "rb"))
