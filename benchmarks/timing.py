"""Timing shared by the benchmark scripts (run as ``python benchmarks/NAME.py``)."""

from __future__ import annotations

import statistics
import time


def median_rate(run, steps_per_call: int, seconds: float, repeats: int) -> float:
    """Median steps/s over ``repeats`` runs of ~``seconds``; ``run(n)`` does n calls and blocks."""
    run(1)  # warm-up: compile, fill caches
    t0 = time.perf_counter()
    run(1)
    calls = max(1, int(seconds / max(time.perf_counter() - t0, 1e-7)))
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run(calls)
        rates.append(calls * steps_per_call / (time.perf_counter() - t0))
    return statistics.median(rates)
