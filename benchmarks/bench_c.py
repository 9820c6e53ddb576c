"""ns/step of the generated C enforcer beside the Python runtime and rtamt (issue 14).

Run: ``.venv/bin/python benchmarks/bench_c.py [steps]``. The C figure is the batch driver's
loop (``CEnforcer.run``: the steps stepped inside C, inputs prepared beforehand); the Python
figure is ``Enforcer.step`` on raw scores; rtamt monitors one STL formula on the same scores.
"""

from __future__ import annotations

import random
import sys
import time
from array import array

from deepguard.enforcer import Enforcer, compile_spec
from deepguard.enforcer.cbackend import SCORE, CEnforcer
from deepguard.specs import load_spec, shipped_spec_path


class _NoAudit:
    def append(self, decision: object, escalated: bool = False) -> None:
        """Drop the record."""


def main(n: int = 1_000_000) -> None:
    spec = load_spec(shipped_spec_path())
    automaton = compile_spec(spec)
    bands = spec.bands.resolve()
    rng = random.Random(0)
    scores = [rng.uniform(0.0, 0.08) for _ in range(n)]
    speeds = [rng.uniform(0.0, 10.0) for _ in range(n)]
    commands = [rng.uniform(0.0, 1.0) for _ in range(3 * n)]
    c = CEnforcer(automaton, bands)
    batch = (
        array("i", [SCORE] * n), array("d", scores), array("i", bytes(4 * n)),
        array("d", speeds), array("i", bytes(4 * n)), array("d", commands),
    )  # fmt: skip
    start = time.perf_counter()
    c.run(*batch)
    c_ns = (time.perf_counter() - start) / n * 1e9
    python = Enforcer(automaton, bands=bands, audit=_NoAudit())
    start = time.perf_counter()
    for i in range(n):
        python.step(
            scores[i], (commands[3 * i], commands[3 * i + 1], commands[3 * i + 2]), speeds[i]
        )
    py_ns = (time.perf_counter() - start) / n * 1e9
    print(f"C enforcer (batch, {n} steps): {c_ns:.1f} ns/step (arrays copied once into C buffers)")
    print(f"Python Enforcer.step:          {py_ns:.1f} ns/step")
    try:
        import rtamt
    except ImportError:
        print("rtamt: not installed")
        return
    m = min(n, 20_000)
    spec_stl = rtamt.StlDiscreteTimeSpecification()
    spec_stl.declare_var("score", "float")
    spec_stl.spec = "historically (score <= 0.069)"
    spec_stl.parse()
    start = time.perf_counter()
    for i in range(m):
        spec_stl.update(i, [("score", scores[i])])
    rt_ns = (time.perf_counter() - start) / m * 1e9
    print(f"rtamt online (historically score <= B3, {m} steps): {rt_ns:.1f} ns/step")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000)
