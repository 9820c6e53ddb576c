"""Spec language v2 figures: states x symbols, compile + prove time, enforcer µs/step.

Run: ``.venv/bin/python benchmarks/bench_v2.py`` (add ``--mutants N`` for a mutation campaign
of the two-signal spec). The one-signal (v1 paper) and two-signal enforcers are measured in the
same run, median over repeated batches of steps.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import time
from pathlib import Path

from deepguard.enforcer import Enforcer, compile_spec
from deepguard.proofs import check, run_mutation_campaign
from deepguard.specs import load_spec, shipped_spec_path

ROOT = Path(__file__).resolve().parents[1]
SPECS = {
    "paper (v1)": shipped_spec_path("deepguard"),
    "two-signal four-level (v2)": ROOT / "examples/specs/v2-two-signals.yaml",
    "speed-dependent (v2)": ROOT / "examples/specs/v2-speed-dependent.yaml",
    "three-signal (v2)": ROOT / "examples/specs/v2-three-signals.yaml",
}


def prove_times() -> dict[str, dict[str, float | int | bool]]:
    """Compile and prove every spec once."""
    rows = {}
    for name, path in SPECS.items():
        start = time.perf_counter()
        automaton = compile_spec(load_spec(path))
        compiled = time.perf_counter()
        report = check(automaton)
        proved = time.perf_counter()
        rows[name] = {
            "states": len(automaton.states),
            "symbols": len(automaton.alphabet),
            "compile_s": round(compiled - start, 3),
            "prove_s": round(proved - compiled, 3),
            "holds": report.holds,
        }
    return rows


def _median_us(enforcer: Enforcer, inputs: list, batches: int = 30) -> float:
    per_step = []
    for _ in range(batches):
        enforcer.reset()
        start = time.perf_counter()
        for verdict, command, speed in inputs:
            enforcer.step(verdict, command, speed)
        per_step.append((time.perf_counter() - start) / len(inputs) * 1e6)
    return round(statistics.median(per_step), 3)


def step_times(n: int = 2000) -> dict[str, float]:
    """Median µs/step, one signal (v1 paper spec, raw scores) and two signals (v2 mapping)."""
    rng = random.Random(0)
    v1_spec = load_spec(SPECS["paper (v1)"])
    one = Enforcer(compile_spec(v1_spec), bands=v1_spec.signals["novelty"].resolve())
    two = Enforcer(compile_spec(load_spec(SPECS["two-signal four-level (v2)"])))
    command = (0.1, 0.5, 0.0)
    scores = [rng.choice((0.01, 0.01, 0.01, 0.052)) for _ in range(n)]
    inputs_one = [(s, command, 8.0) for s in scores]
    inputs_two = [({"novelty": s, "uncertainty": 0.1}, command, 8.0) for s in scores]
    return {
        "one_signal_us": _median_us(one, inputs_one),
        "two_signal_us": _median_us(two, inputs_two),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--mutants", type=int, default=0)
    args = parser.parse_args()
    result: dict = {"specs": prove_times(), "enforcer": step_times()}
    if args.mutants:
        start = time.perf_counter()
        automaton = compile_spec(load_spec(SPECS["two-signal four-level (v2)"]))
        report = run_mutation_campaign(automaton, sample=args.mutants)
        result["mutation"] = {
            "mutants": report.mutants,
            "breaking": report.breaking,
            "score": report.score,
            "false_alarms": report.false_alarms,
            "wall_s": round(time.perf_counter() - start, 1),
        }
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
