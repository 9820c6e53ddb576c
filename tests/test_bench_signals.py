"""benchmarks/bench_signals.py: the per-signal cost and loop-ratio benchmark (issue 12).

The smoke test runs the CI-sized benchmark (``--quick``, about 25 s on 2 cores) and checks
what a reader of its JSON relies on: every signal has a cost row and a loop row, the loop's
guard never restricted the car (so the ratio is the guard's cost, not hand-overs), and each
guard spec is proved.
"""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _module() -> ModuleType:
    """The benchmark program as a module (its folder on ``sys.path``, as when it is run)."""
    if str(ROOT / "benchmarks") not in sys.path:
        sys.path.insert(0, str(ROOT / "benchmarks"))
    spec = importlib.util.spec_from_file_location(
        "bench_signals", ROOT / "benchmarks" / "bench_signals.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


bench = _module()


@pytest.mark.parametrize(
    "signals", [["cross_track_error"], ["mc_dropout_t16"], list(bench.COMBINED)]
)
def test_guard_spec_is_proved_and_escalates_only_at_its_cuts(signals: list[str]) -> None:
    from deepguard.enforcer import Enforcer, compile_spec
    from deepguard.proofs import check

    spec = bench.guard_spec(signals)
    assert spec.signal_names == tuple(signals)
    automaton = compile_spec(spec)
    assert check(automaton).holds
    enforcer = Enforcer(automaton)
    calm = {s: 50.0 for s in signals}  # TLC urgency tops out at 1/dt = 50 s⁻¹
    assert enforcer.step(calm, (0.1, 0.5, 0.0), 12.0).level == 0
    alarm = calm | {signals[-1]: bench.NEVER_CUTS["B3"]}
    decision = enforcer.step(alarm, (0.1, 0.5, 0.0), 12.0)
    assert decision.level == 2 and decision.command.throttle == 0.0


def test_table_says_when_the_loop_was_skipped() -> None:
    row = {"median_us": 1.5, "p99_us": 2500.0, "samples": 10, "faults": 0}
    text = bench.table({"cost": {"drift_rate": row}, "loop": {"skipped": "--no-loop"}})
    assert "| `drift_rate` | 1.50 µs | 2.50 ms | 10 | 0 |" in text
    assert "skipped: --no-loop" in text


@pytest.mark.slow  # a real benchmark run (~15-30 s); the table rendering is tested by default
def test_quick_run_writes_every_signal(tmp_path: Path) -> None:
    pytest.importorskip("torch")
    pytest.importorskip("gymnasium")
    pytest.importorskip("Box2D")
    out = tmp_path / "signals.json"
    assert bench.main(["--quick", "--json", str(out)]) == 0
    results = json.loads(out.read_text())
    meta = results["meta"]
    assert meta["cpus"] >= 1 and meta["platform"] and meta["threads"] == 1
    cost, loop = results["cost"], results["loop"]
    every = (*bench.VEHICLE_SIGNALS, *bench.FRAME_SIGNALS)
    for name in (*every, "dave2_forward", "guard_decide", "guard_loop_step"):
        row = cost[name]
        assert row["samples"] > 0 and 0.0 <= row["median_us"] <= row["p99_us"], name
        assert row.get("faults", 0) == 0, name  # the normal path was timed, not a fault
    # the vehicle-state signals cost microseconds, far below one DAVE-2 forward
    slowest_vehicle = max(cost[n]["median_us"] for n in bench.VEHICLE_SIGNALS)
    assert slowest_vehicle * 10 < cost["dave2_forward"]["median_us"]
    assert set(loop) == {*every, "combined"}
    for name, row in loop.items():
        assert row["proved"] and row["max_level"] == 0 and row["handovers"] == 0, name
        best = row["guarded_steps_per_s"] / row["unguarded_steps_per_s"]
        assert math.isclose(row["ratio"], best, abs_tol=0.01), name
        assert len(row["guarded_runs"]) == len(row["unguarded_runs"]) >= 1
    assert loop["combined"]["signals"] == list(bench.COMBINED)
