"""Medians of repeated timings (the machines are shared and noisy, so we quote medians)."""

from __future__ import annotations

import statistics
import time


def median_seconds(function, repeats: int = 20, warmup: int = 2) -> float:
    """Median wall time of ``function()`` over ``repeats`` calls, after ``warmup`` calls."""
    for _ in range(warmup):
        function()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def report(name: str, value: float, unit: str, target: str = "") -> None:
    """Print one figure in a fixed layout."""
    suffix = f"   (target: {target})" if target else ""
    print(f"{name:<58} {value:>12.3f} {unit}{suffix}", flush=True)
