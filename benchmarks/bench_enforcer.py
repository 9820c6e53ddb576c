"""Benchmark: the enforcer's step time vs rtamt's online STL update, side by side.

The rtamt monitor is the persistence check the enforcer's self-healing window decides,
``historically[0:k](score > theta)`` with k = ``timing.warning_after`` and θ = B1; the enforcer
does more per step (full band abstraction, automaton step, command edit, audit).

Run: ``python benchmarks/bench_enforcer.py [--steps N]`` (needs the ``bench`` extra: rtamt).
Prints the median microseconds per step over chunks of 1,000 steps of one long random trace.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from importlib.metadata import version

from bench_timing import score_trace

from deepguard.enforcer import Enforcer, compile_spec
from deepguard.specs import load_spec, shipped_spec_path

CHUNK = 1000


def time_chunks(step, scores: list[float]) -> list[float]:
    """Microseconds per step for each chunk of :data:`CHUNK` consecutive steps."""
    out = []
    clock = time.perf_counter
    for start in range(0, len(scores) - CHUNK + 1, CHUNK):
        chunk = scores[start : start + CHUNK]
        t0 = clock()
        for i, score in enumerate(chunk, start):
            step(i, score)
        out.append((clock() - t0) / CHUNK * 1e6)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000)
    args = parser.parse_args()
    spec = load_spec(shipped_spec_path("deepguard"))
    scores = score_trace(args.steps)
    k, theta = spec.timing.warning_after, spec.signals["novelty"].cuts["B1"]

    enforcer = Enforcer(compile_spec(spec), bands=spec.signals["novelty"].resolve())
    command = (0.05, 0.5, 0.0)

    def enforcer_step(i: int, score: float) -> None:
        enforcer.step(score, command, 8.0)

    import rtamt

    monitor = rtamt.StlDiscreteTimeSpecification()
    monitor.declare_var("score", "float")
    monitor.declare_var("out", "float")
    monitor.spec = f"out = historically[0:{k}](score > {theta})"
    monitor.parse()

    def rtamt_step(i: int, score: float) -> None:
        monitor.update(i, [("score", score)])

    rtamt_steps = min(args.steps, 50_000)  # rtamt is slower; 50 chunks give a stable median
    time_chunks(enforcer_step, scores[: CHUNK * 5])  # warm up
    enforcer.reset()
    enforcer.audit.clear()
    ours = time_chunks(enforcer_step, scores)
    theirs = time_chunks(rtamt_step, scores[:rtamt_steps])
    ours_med, theirs_med = statistics.median(ours), statistics.median(theirs)
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"Python {platform.python_version()}, rtamt {version('rtamt')}"
    )
    print(f"trace: {args.steps} steps ({enforcer.audit.last_seq} audited decisions)")
    print(
        f"deepguard Enforcer.step   median {ours_med:6.3f} us/step "
        f"(p90 {statistics.quantiles(ours, n=10)[-1]:.3f})"
    )
    print(
        f"rtamt historically[0:{k}] median {theirs_med:6.3f} us/step "
        f"(p90 {statistics.quantiles(theirs, n=10)[-1]:.3f})"
    )
    print(
        f"speed-up: {theirs_med / ours_med:.1f}x (target >= 3x); "
        f"target <= 2 us/step: {'met' if ours_med <= 2 else 'missed'}"
    )


if __name__ == "__main__":
    main()
