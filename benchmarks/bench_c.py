"""ns/step of the generated C enforcer beside the Python runtime and rtamt, in one run (issue 14).

Run: ``.venv/bin/python benchmarks/bench_c.py [steps]``. The C figures are timed *inside C*
(``CEnforcer.bench``: ``clock_gettime(CLOCK_MONOTONIC)`` around a loop over pre-filled input
arrays, a volatile sink per step, the library built with ``-O2``), so no array copy or ctypes
call is in them: once with bands given (the table step alone) and once with raw scores (the
band search included). Python is ``Enforcer.step`` on raw scores; rtamt monitors one STL
formula on the same scores. Specs: the v1 paper spec and the two-signal v2 example.
"""

from __future__ import annotations

import platform
import random
import sys
import time
from pathlib import Path
from typing import Any

from deepguard.enforcer import Enforcer, compile_spec
from deepguard.enforcer.cbackend import SCORE, CEnforcer
from deepguard.specs import load_spec, shipped_spec_path

TWO_SIGNALS = Path(__file__).resolve().parents[1] / "examples" / "specs" / "v2-two-signals.yaml"


class _NoAudit:
    def append(self, decision: object, escalated: bool = False) -> None:
        """Drop the record."""


def _c_ns(c: CEnforcer, batch: tuple[Any, ...], n: int) -> float:
    """Best of 5 in-C timings of ``n`` steps (one warm-up pass first)."""
    c.bench(*batch)
    return min(c.bench(*batch, repeat=max(1, 2_000_000 // n)) for _ in range(5))


def bench_paper(n: int, rng: random.Random) -> dict[str, float]:
    """The paper spec: C (bands, scores), Python Enforcer.step."""
    spec = load_spec(shipped_spec_path())
    automaton = compile_spec(spec)
    bands = spec.signals["novelty"].resolve()
    scores = [rng.uniform(0.0, 0.08) for _ in range(n)]
    zones = [sum(c <= s for c in bands.cuts) for s in scores]
    speeds = [rng.uniform(0.0, 10.0) for _ in range(n)]
    commands = [rng.uniform(0.0, 1.0) for _ in range(3 * n)]
    c = CEnforcer(automaton, bands)
    none = [0] * n
    row = {
        "C, bands in": _c_ns(c, (zones, scores, speeds, none, commands), n),
        "C, scores in": _c_ns(c, ([SCORE] * n, scores, speeds, none, commands), n),
    }
    python = Enforcer(automaton, bands=bands, audit=_NoAudit())
    start = time.perf_counter()
    for i in range(n):
        python.step(
            scores[i], (commands[3 * i], commands[3 * i + 1], commands[3 * i + 2]), speeds[i]
        )
    row["Python Enforcer.step"] = (time.perf_counter() - start) / n * 1e9
    return row


def bench_two_signals(n: int, rng: random.Random) -> dict[str, float]:
    """The two-signal example: C (bands, scores), Python Enforcer.step."""
    automaton = compile_spec(load_spec(TWO_SIGNALS))
    cuts = [tuple(s.resolve().cuts) for s in automaton.spec.signals.values()]
    names = automaton.signals
    scores = [rng.uniform(0.0, 1.3 * cs[-1]) for _ in range(n) for cs in cuts]
    bands = [sum(c <= s for c in cuts[i % len(cuts)]) for i, s in enumerate(scores)]
    speeds = [rng.uniform(0.0, 10.0) for _ in range(n)]
    commands = [rng.uniform(0.0, 1.0) for _ in range(3 * n)]
    c = CEnforcer(automaton)
    none = [0] * n
    row = {
        "C, bands in": _c_ns(c, (bands, scores, speeds, none, commands), n),
        "C, scores in": _c_ns(c, ([SCORE] * len(scores), scores, speeds, none, commands), n),
    }
    python = Enforcer(automaton, audit=_NoAudit())
    k = len(names)
    verdicts = [dict(zip(names, scores[i * k : i * k + k])) for i in range(n)]
    start = time.perf_counter()
    for i in range(n):
        python.step(
            verdicts[i], (commands[3 * i], commands[3 * i + 1], commands[3 * i + 2]), speeds[i]
        )
    row["Python Enforcer.step"] = (time.perf_counter() - start) / n * 1e9
    return row


def bench_rtamt(n: int, rng: random.Random) -> float | None:
    """rtamt online, ``historically (score <= B3)`` on one score per step (None: not installed)."""
    try:
        import rtamt
    except ImportError:
        return None
    m = min(n, 20_000)
    scores = [rng.uniform(0.0, 0.08) for _ in range(m)]
    spec_stl = rtamt.StlDiscreteTimeSpecification()
    spec_stl.declare_var("score", "float")
    spec_stl.spec = "historically (score <= 0.069)"
    spec_stl.parse()
    start = time.perf_counter()
    for i in range(m):
        spec_stl.update(i, [("score", scores[i])])
    return (time.perf_counter() - start) / m * 1e9


def main(n: int = 200_000) -> None:
    """Print the ns/step table."""
    rng = random.Random(0)
    rows = {
        "paper spec (1 score)": bench_paper(n, rng),
        "two signals": bench_two_signals(n, rng),
    }
    rt = bench_rtamt(n, rng)
    print(f"# {platform.machine()} {platform.processor() or ''} python {platform.python_version()}")
    print(f"# C timed inside C over {n} pre-filled steps (best of 5, -O2); ns/step")
    print(f"| spec | {' | '.join(next(iter(rows.values())))} | rtamt (1 STL formula) |")
    print("|---|" + "---|" * (len(next(iter(rows.values()))) + 1))
    for name, row in rows.items():
        cells = " | ".join(f"{v:.1f}" for v in row.values())
        rt_cell = "not installed" if rt is None else f"{rt:.0f}" if "v1" in name else "-"
        print(f"| {name} | {cells} | {rt_cell} |")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200_000)
