"""Peak RSS of an enforcer-only process (a row of ``deepguard bench``): imports only
``deepguard.enforcer`` + ``deepguard.specs``, steps the paper spec's enforcer STEPS times on
random scores, prints one JSON line (``ru_maxrss_kb``, the audited decisions, and the heavy
modules that were loaded: there must be none).

Run: ``python benchmarks/rss_enforcer_only.py [STEPS]`` (``bench_guard.py`` runs it in a fresh
process through a launcher, so that its ``ru_maxrss`` is its own).
"""

from __future__ import annotations

import json
import random
import resource
import sys

from deepguard.enforcer import Enforcer, compile_spec
from deepguard.specs import load_spec, shipped_spec_path


def main(argv: list[str]) -> int:
    """Step the enforcer and print the figures."""
    steps = int(argv[0]) if argv else 100_000
    spec = load_spec(shipped_spec_path("deepguard"))
    enforcer = Enforcer(compile_spec(spec), bands=spec.signals["novelty"].resolve())
    rng = random.Random(0)
    for _ in range(steps):
        enforcer.step(rng.uniform(0.0, 0.09), (0.05, 0.5, 0.0), rng.uniform(0.0, 20.0))
    heavy = [m for m in ("numpy", "torch", "gymnasium", "scipy") if m in sys.modules]
    figures = {
        "ru_maxrss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
        "audited": enforcer.audit.last_seq,
        "heavy_modules": heavy,
    }
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
