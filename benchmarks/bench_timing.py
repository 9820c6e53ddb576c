"""Timing helpers of the benchmarks: a score trace through every band, per-call timings with
the clock's own overhead subtracted, and their median / p99 / mean.

Imported by the benchmark programs of this folder (run as scripts, so this folder is on
``sys.path``).

>>> trace = score_trace(5)
>>> len(trace), all(s >= 0 for s in trace)
(5, True)
"""

from __future__ import annotations

import math
import random
import statistics
import time
from collections.abc import Callable


def score_trace(n: int, seed: int = 0) -> list[float]:
    """Scores that wander through every band: nominal stretches, transients, long anomalies."""
    rng = random.Random(seed)
    scores, level = [], 0.03
    for _ in range(n):
        if rng.random() < 0.01:
            level = rng.choice([0.03, 0.03, 0.052, 0.057, 0.063, 0.08])
        scores.append(max(0.0, level + rng.gauss(0, 0.004)))
    return scores


def clock_overhead_ns(n: int = 20_000) -> float:
    """The median time of one ``perf_counter_ns`` pair (ns): subtracted from every timing."""
    clock = time.perf_counter_ns
    samples = []
    for _ in range(n):
        t0 = clock()
        samples.append(clock() - t0)
    return statistics.median(samples)


def latency_stats(samples_ns: list[float], overhead_ns: float) -> dict[str, float]:
    """Median, p99 and mean in µs of per-call timings, less the clock's overhead.

    >>> latency_stats([1000.0] * 99 + [3000.0], 0.0)["p99_us"]
    1.0
    """
    us = sorted(max(0.0, s - overhead_ns) / 1000 for s in samples_ns)
    return {
        "median_us": round(statistics.median(us), 3),
        "p99_us": round(us[max(0, math.ceil(0.99 * len(us)) - 1)], 3),  # nearest rank
        "mean_us": round(statistics.fmean(us), 3),
        "samples": len(us),
    }


def time_calls(call: Callable[[int, float], object], scores: list[float]) -> list[float]:
    """The time (ns) of ``call(i, score)`` for each score, in order."""
    clock = time.perf_counter_ns
    out = []
    for i, score in enumerate(scores):
        t0 = clock()
        call(i, score)
        out.append(clock() - t0)
    return out
