"""Where RL-DT's step goes, kernel by kernel: a ``perf`` profile with numba's compiled code named.

``bench_step_parts`` times RL-DT's compiled calls from Python; inside a call it cannot see which
kernel, or numba's reference counting, takes the time.  ``perf`` can sample the machine code
itself, but numba's code is made (or loaded from its cache) at run time, so perf sees only
addresses.  This names them: in a process of its own, RL-DT runs a warm-up trial (which loads every
kernel), then writes the perf map perf reads for such code (``/tmp/perf-<pid>.map``: address, size
and name of each compiled function, read from the object code numba loaded).  perf then samples the
timed trials alone (it attaches once the warm-up is done), and the report sums the samples by part:
each kernel, numba's reference counting (``NRT_incref``, ``NRT_decref``), the Python interpreter,
numpy, the C library (mostly ``malloc``), the operating system.  Each share is also given as
microseconds of the step (the share times the process's CPU time per step).

It needs ``perf`` and leave to profile one's own processes (``kernel.perf_event_paranoid`` at most
2); without them it prints why and returns.  It reads numba's compiled objects through numba's
internals (``numba.core.codegen``); where those differ (another numba version) it says so.

The timed trials are all trial 0 of experiment 2's workload, the trial the step ratio
(``bench_experiments --ratio``) and ``bench_step_parts`` time; ``--varied`` times trials 0, 1, 2, ...
instead.  The two differ: on trial 0 the planner is about a tenth of the step, on trials 1-3 about a
fifth (timed with the calls' own clocks, 0.66-0.75 solves a step), which is what made this profile and
``bench_step_parts`` seem to disagree on it.

``--agent q-learning`` profiles Q-learning on the same workload instead: its interpreter share is mostly
the environment's and the episode loop's, which RL-DT's step holds too.  ``--agent both`` profiles RL-DT, then
Q-learning, and bounds what RL-DT's own Python costs (``without_own_python``): its interpreter time less
Q-learning's is at least that, so RL-DT's step with none of it left would be at most the rest, and reaching
4x Q-learning's step (issue 12) with the compiled code as it is needs at least that share of it removed (0 where
the step is within 4x already, as it can read in a phase where the machine slows Q-learning's step more).
The two profiles alternate for ``--rounds`` rounds (the machine's speed drifts between them); the bound is
given per round and as medians.

Run with ``python -m benchmarks.bench_kernels`` (``--agent``, ``--trials``, ``--varied``, ``--rounds``,
``--episodes``, ``--top``).
"""

from __future__ import annotations

import argparse
import collections
import os
import re
import shutil
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
ENV_ID = "rldt_course/PenaltyKickTable-v0"
ENV_KWARGS = {"ball_offset_mm": None}  # experiment 2: the ball anywhere
_REFCOUNT = ("NRT_incref", "NRT_decref")
# The agents it profiles: --agent's name -> (the class in rldt_course.agents, the name it prints).
AGENTS = {"rl-dt": ("RLDT", "RL-DT"), "q-learning": ("QLearning", "Q-learning")}
AGENT_NAMES = tuple(AGENTS)
_NRT_FUNCTIONS = (*_REFCOUNT, "NRT_MemInfo_data_fast", "nrt_atomic_add", "nrt_atomic_sub", "nrt_atomic_cas")


# --- naming numba's code -------------------------------------------------------------------------------------
def elf_functions(object_code: bytes) -> list[tuple[str, int]]:
    """The functions an ELF-64 object defines: (symbol name, size in bytes), from its symbol table."""
    return [(name, size) for name, size, _, _ in _elf_symbols(object_code)]


def _elf_symbols(object_code: bytes) -> list[tuple[str, int, int, int]]:
    """The functions an ELF-64 object defines: (symbol name, size, offset in its section, section number)."""
    if object_code[:4] != b"\x7fELF" or object_code[4] != 2:
        raise ValueError("not a 64-bit ELF object")
    endian = "<" if object_code[5] == 1 else ">"
    (section_offset,) = struct.unpack_from(endian + "Q", object_code, 0x28)
    entry_size, n_sections = struct.unpack_from(endian + "HH", object_code, 0x3A)
    sections = [struct.unpack_from(endian + "IIQQQQIIQQ", object_code, section_offset + i * entry_size)
                for i in range(n_sections)]
    functions = []
    for _, kind, _, _, offset, size, link, _, _, symbol_size in sections:
        if kind != 2 or symbol_size == 0:  # SHT_SYMTAB
            continue
        strings_offset = sections[link][4]
        for at in range(offset, offset + size, symbol_size):
            name_at, info, _, defined_in, value, length = struct.unpack_from(endian + "IBBHQQ", object_code, at)
            if info & 0xF != 2 or defined_in == 0:  # STT_FUNC, defined here
                continue
            end = object_code.index(b"\0", strings_offset + name_at)
            functions.append((object_code[strings_offset + name_at:end].decode(), length, value, defined_in))
    return functions


def readable_name(symbol: str) -> str:
    """``rldt_course.tree_group._add_transition`` for numba's mangled ``_ZN11rldt_course10tree_group15_add...B4v1..``."""
    match = re.match(r"_ZN((?:\d+\w+?)+?)B\d", symbol)
    if not match:
        return symbol
    text, parts = match.group(1), []
    while text and text[0].isdigit():
        digits = re.match(r"\d+", text).group()
        n = int(digits)
        parts.append(text[len(digits):len(digits) + n])
        text = text[len(digits) + n:]
    return ".".join(parts) or symbol


class _ObjectCodeLog:
    """Keeps the object code of every library numba loads from its cache (numba keeps only the loaded code)."""

    def __init__(self) -> None:
        self.libraries: list[tuple[Any, bytes]] = []
        from numba.core import codegen

        self._codegen = codegen
        self._original = codegen.CPUCodeLibrary._unserialize.__func__
        log, original = self.libraries, self._original

        def _unserialize(cls, code_generator, state):
            library = original(cls, code_generator, state)
            name, kind, data = state
            if kind == "object":
                log.append((library, data[0]))
            return library

        codegen.CPUCodeLibrary._unserialize = classmethod(_unserialize)

    def close(self) -> None:
        self._codegen.CPUCodeLibrary._unserialize = classmethod(self._original)


def perf_map_entries(log: _ObjectCodeLog) -> dict[int, tuple[int, str]]:
    """address -> (size, readable name) of every compiled function in this process: those loaded from numba's
    cache (``log``), those compiled here, and numba's reference counting."""
    import gc

    from numba.core.registry import CPUDispatcher
    from numba.core.runtime import nrt

    objects = list(log.libraries)
    own: dict[int, list[str]] = collections.defaultdict(list)  # id(library) -> the symbols of its kernel itself
    for candidate in gc.get_objects():
        if type(candidate) is CPUDispatcher:
            for result in candidate.overloads.values():
                library = result.library
                own[id(library)] += [result.fndesc.mangled_name, result.fndesc.llvm_cpython_wrapper_name]
                try:
                    objects.append((library, library._get_compiled_object()))
                except Exception:  # (loaded from the cache: its object is in the log)
                    pass
    entries: dict[int, tuple[int, str]] = {}
    copies: dict[int, tuple[int, str]] = {}
    for library, object_code in objects:
        # numba links a kernel's callees into its own code: a function may be in several objects, and the engine
        # gives the address of one copy.  Each object's code is loaded as one block: where its kernel's own
        # function lies (less its offset) the block begins, and every function of it with it, the copies too.
        engine = library._codegen._engine
        symbols = _elf_symbols(object_code)
        starts: dict[int, int] = {}
        for symbol, _, offset, section in symbols:
            if symbol in own.get(id(library), ()):
                address = engine.get_function_address(symbol)
                if address:
                    starts.setdefault(section, address - offset)
        for symbol, size, offset, section in symbols:
            address = engine.get_function_address(symbol)
            if address:
                entries[address] = (max(size, 1), readable_name(symbol))
            if section in starts:
                copies[starts[section] + offset] = (max(size, 1), readable_name(symbol))
    for address, entry in copies.items():
        entries.setdefault(address, entry)
    try:
        runtime = nrt.rtsys.library
    except RuntimeError:  # (numba's runtime never started: no compiled code ran, as in Q-learning's step)
        runtime = None
    for name in _NRT_FUNCTIONS if runtime is not None else ():
        address = runtime.get_pointer_to_function(name)
        if address:
            entries.setdefault(address, (0, name))
    # A function no object gives a size for (the runtime's) runs to the next one, at most 256 bytes.  A function
    # that several objects hold (numba links a kernel's callees into it) is found at one address, that of the copy
    # loaded first, but its size is from the last object read: each ends where the next function begins.
    addresses = sorted(entries)
    for i, address in enumerate(addresses):
        size, name = entries[address]
        following = addresses[i + 1] if i + 1 < len(addresses) else address + max(size, 256)
        entries[address] = (min(size or 256, following - address), name)
    return entries


def write_perf_map(entries: dict[int, tuple[int, str]], path: Path) -> None:
    with open(path, "w") as handle:
        for address in sorted(entries):
            size, name = entries[address]
            handle.write(f"{address:x} {size:x} {name}\n")


# --- the profiled process -----------------------------------------------------------------------------------------
def _child(trials: int, n_episodes: int, agent_name: str = "rl-dt", varied: bool = False) -> None:
    """Warm up, write the perf map, say so, wait for the profiler, run the timed trials, report their CPU."""
    log = _ObjectCodeLog()
    from rldt_course import agents
    from rldt_course.experiments import run_trial

    agent = getattr(agents, AGENTS[agent_name][0])
    run_trial(agent, ENV_ID, trial=1, n_episodes=n_episodes, env_kwargs=ENV_KWARGS)  # every kernel loaded
    log.close()
    write_perf_map(perf_map_entries(log), Path(f"/tmp/perf-{os.getpid()}.map"))
    print("ready", flush=True)
    sys.stdin.readline()  # the profiler is attached
    started, steps = time.process_time(), 0
    for trial in range(trials):
        frame = run_trial(agent, ENV_ID, trial=trial if varied else 0, n_episodes=n_episodes, env_kwargs=ENV_KWARGS)
        steps += int(frame["steps"].sum())
    print(f"done {(time.process_time() - started) / steps * 1e6:.3f} {steps}", flush=True)
    # Exit only once the profiler has stopped: the interpreter's shutdown (a full garbage collection, numba's and
    # LLVM's teardown) would otherwise be sampled with the trials, a fifth of the samples, all charged to the step.
    sys.stdin.readline()


# --- the report ---------------------------------------------------------------------------------------------------
def parts_of_report(report: str) -> collections.Counter:
    """Shares (per cent) by part from ``perf report --sort dso,symbol`` text: each kernel by name, numba's
    reference counting, and the rest by library."""
    parts: collections.Counter = collections.Counter()
    for line in report.splitlines():
        match = re.match(r"\s*([\d.]+)%\s+(\S.*?)\s+\[[.k]\]\s+(\S+)", line)  # (then perf's IPC columns)
        if not match:
            continue
        share, library, symbol = float(match.group(1)), match.group(2).strip(), match.group(3)
        if symbol in _REFCOUNT:
            parts["numba's reference counting (NRT_incref, NRT_decref)"] += share
        elif library.startswith("[JIT]") and symbol.startswith("rldt_course."):
            parts[symbol] += share
        elif library.startswith("[JIT]"):
            parts["other compiled code (numba's runtime, typed lists)"] += share
        elif library.startswith("libpython"):
            parts["the Python interpreter"] += share
        elif "multiarray" in library or "umath" in library or "numpy" in library:
            parts["numpy"] += share
        elif library.startswith("libc"):
            parts["the C library (malloc, memcpy)"] += share
        elif library.startswith("[kernel"):
            parts["the operating system"] += share
        else:
            parts[f"other: {library}"] += share
    return parts


def _why_not() -> str | None:
    """Why perf cannot profile here (None: it can)."""
    if shutil.which("perf") is None:
        return "perf is not installed"
    paranoid = Path("/proc/sys/kernel/perf_event_paranoid")
    if paranoid.exists() and int(paranoid.read_text().split()[0]) > 2:
        return f"kernel.perf_event_paranoid is {paranoid.read_text().strip()}: perf may not profile processes here"
    return None


def profile(agent: str, trials: int, episodes: int, varied: bool = False) -> tuple[float, int, collections.Counter]:
    """Profile ``agent``'s timed trials in a process of its own: (CPU us a step, steps, shares by part)."""
    with tempfile.TemporaryDirectory() as folder:
        data = Path(folder) / "perf.data"
        command = [sys.executable, "-m", "benchmarks.bench_kernels", "--child", "--agent", agent, "--trials",
                   str(trials), "--episodes", str(episodes), *(["--varied"] if varied else [])]
        child = subprocess.Popen(command, cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        perf_map = Path(f"/tmp/perf-{child.pid}.map")
        try:
            if child.stdout.readline().strip() != "ready":
                raise RuntimeError("the profiled process stopped before its warm-up was done")
            recorder = subprocess.Popen(["perf", "record", "-F", "999", "-p", str(child.pid), "-o", str(data)],
                                        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            time.sleep(0.5)  # (perf attached)
            child.stdin.write("go\n")
            child.stdin.flush()
            done = child.stdout.readline().split()
            recorder.send_signal(signal.SIGINT)
            _, errors = recorder.communicate()
            child.stdin.write("stop\n")
            child.stdin.flush()
            child.wait()
            if len(done) != 3 or not data.exists():
                raise RuntimeError(f"perf recorded nothing: {errors.strip()[-300:]}")
            report = subprocess.run(["perf", "report", "-i", str(data), "--no-children", "--sort", "dso,symbol",
                                     "--stdio", "-g", "none"], capture_output=True, text=True).stdout
        finally:
            if child.poll() is None:
                child.kill()
            perf_map.unlink(missing_ok=True)
    return float(done[1]), int(done[2]), parts_of_report(report)


INTERPRETER = "the Python interpreter"


def without_own_python(rldt: tuple[float, collections.Counter], q_learning: tuple[float, collections.Counter]) -> dict:
    """What RL-DT's step would be with none of its own Python left, at most, from the two agents' profiles
    ((us a step, shares) each): its interpreter time less Q-learning's is at least its own Python, since
    Q-learning's holds the environment's and the loop's (which RL-DT's holds too) and Q-learning's own."""
    (rldt_step, rldt_parts), (q_step, q_parts) = rldt, q_learning
    rldt_python = rldt_parts[INTERPRETER] / 100 * rldt_step
    q_python = q_parts[INTERPRETER] / 100 * q_step
    own = max(0.0, rldt_python - q_python)
    over = rldt_step - 4 * q_step  # how far the step is above 4x Q-learning's (at or below it: nothing to remove)
    if over <= 0.0:
        to_remove = 0.0
    else:
        to_remove = over / own if own else float("inf")
    return {"ratio": rldt_step / q_step, "own python at least": own, "step without it at most": rldt_step - own,
            "ratio without it at most": (rldt_step - own) / q_step,
            "share of its own python to remove for 4x": to_remove}


def _print_profile(agent: str, trials: int, varied: bool, us_per_step: float, steps: int,
                   parts: collections.Counter, top: int) -> None:
    name = AGENTS[agent][1]
    which = f"trials 0-{trials - 1}" if varied else f"trial 0, {trials} time{'s' if trials != 1 else ''}"
    print(f"{name} step on experiment 2's workload ({which}), {steps} steps: {us_per_step:.2f} us CPU")
    print(f"{'part':<72} {'share':>7} {'us a step':>10}")
    for part, share in parts.most_common(top):
        print(f"{part:<72} {share:6.2f}% {share / 100 * us_per_step:10.3f}")
    compiled = sum(share for part, share in parts.items() if part.startswith("rldt_course."))
    print(f"{'(our kernels together)':<72} {compiled:6.2f}% {compiled / 100 * us_per_step:10.3f}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", default="rl-dt", choices=(*AGENT_NAMES, "both"),
                        help="the agent profiled (both: RL-DT, then Q-learning, and what RL-DT's own Python costs)")
    parser.add_argument("--trials", type=int, default=8, help="timed trials (each trial 0, the ratio's workload)")
    parser.add_argument("--varied", action="store_true", help="time trials 0, 1, 2, ... instead")
    parser.add_argument("--episodes", type=int, default=1500)
    parser.add_argument("--top", type=int, default=15, help="parts to print")
    parser.add_argument("--rounds", type=int, default=3, help="with --agent both: pairs of profiles (medians)")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        _child(args.trials, args.episodes, args.agent, args.varied)
        return
    reason = _why_not()
    if reason is not None:
        print(f"bench_kernels: {reason}; nothing profiled")
        return
    if args.agent != "both":
        us_per_step, steps, parts = profile(args.agent, args.trials, args.episodes, args.varied)
        _print_profile(args.agent, args.trials, args.varied, us_per_step, steps, parts, args.top)
        return
    # The two agents in turn, round after round: a shared machine's speed drifts between two profiles run
    # minutes apart, and the bound compares two of them.  Each round's bound, then their medians.
    bounds = []
    for round_ in range(args.rounds):
        profiles = {}
        for agent in AGENT_NAMES if round_ % 2 == 0 else AGENT_NAMES[::-1]:
            us_per_step, steps, parts = profile(agent, args.trials, args.episodes, args.varied)
            if round_ == 0:
                _print_profile(agent, args.trials, args.varied, us_per_step, steps, parts, args.top)
                print()
            profiles[agent] = us_per_step, parts
        bounds.append(without_own_python(profiles["rl-dt"], profiles["q-learning"]))
        print(f"round {round_ + 1}: " + ", ".join(f"{key} {value:.2f}" for key, value in bounds[-1].items()),
              flush=True)
    median = {key: statistics.median(bound[key] for bound in bounds) for key in bounds[0]}
    lines = [("RL-DT / Q-learning CPU a step", median["ratio"], "x"),
             ("RL-DT's own Python: its interpreter time less Q-learning's (at least)", median["own python at least"],
              "us"),
             ("RL-DT's step with none of it left (at most)", median["step without it at most"], "us"),
             ("  the same, as a multiple of Q-learning's step", median["ratio without it at most"], "x"),
             ("share of that Python to remove for 4x, with the compiled code as it is",
              100 * median["share of its own python to remove for 4x"], "%")]
    print(f"medians of {args.rounds} rounds:")
    for label, value, unit in lines:
        print(f"{label:<72} {value:8.2f} {unit}")


if __name__ == "__main__":
    main()
