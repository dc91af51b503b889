"""The full ``python -m rldt_course reproduce``: its wall time on 2 workers, and its CPU time.

Run with ``python -m benchmarks.bench_reproduce`` (``--repeats N`` for a median of N runs; one run
takes minutes).  Target (issue 12): under 3 minutes on a 2-core machine.  Each run starts from an
empty output folder (a reproduce resumes the trials it finds) and runs the command line as a user
does, imports and figures included.  On a shared machine the wall clock counts everybody's work:
the CPU time of the run and its workers, divided by the 2 cores, is what it takes on a free
2-core machine, and the load average says how shared the machine was.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.timing import report

TARGET_SECONDS = 180.0


def time_reproduce(jobs: int = 2, extra: list[str] | None = None) -> tuple[float, float]:
    """(wall seconds, CPU seconds of the process and its workers) of one full reproduce into a fresh folder."""
    with tempfile.TemporaryDirectory(prefix="rldt_reproduce_") as folder:
        command = [sys.executable, "-m", "rldt_course", "reproduce", "--out", str(Path(folder) / "results"),
                   "--jobs", str(jobs), *(extra or [])]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        started = time.perf_counter()
        done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        wall = time.perf_counter() - started
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if done.returncode:
            raise RuntimeError(f"{' '.join(command)} failed ({done.returncode}):\n{done.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_reproduce", description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1, help="runs (median); each takes minutes")
    parser.add_argument("--jobs", type=int, default=2, help="reproduce's joblib workers (default 2, the target's cores)")
    args, _ = parser.parse_known_args(argv)
    walls, cpus, loads = [], [], []
    for _ in range(args.repeats):
        load_before = os.getloadavg()[0]
        wall, cpu = time_reproduce(args.jobs)
        walls.append(wall)
        cpus.append(cpu)
        loads.append((load_before, os.getloadavg()[0]))
    report(f"full reproduce, --jobs {args.jobs}, wall (median of {args.repeats})", statistics.median(walls), "s",
           f"< {TARGET_SECONDS:.0f} s")
    report("full reproduce, CPU of the run and its workers / 2 cores (median)", statistics.median(cpus) / 2, "s",
           f"< {TARGET_SECONDS:.0f} s")
    print("load average (1 min) before / after each run: "
          + ", ".join(f"{before:.1f} / {after:.1f}" for before, after in loads), flush=True)


if __name__ == "__main__":
    main()
