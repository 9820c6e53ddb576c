"""Loop adapters: a failing monitor never crashes the loop; the gymnasium wrapper is optional."""

from __future__ import annotations

import subprocess
import sys

import pytest

from deepguard.enforcer import Enforcer, Guard, compile_spec
from deepguard.specs import Verdict, load_spec, shipped_spec_path

SPEC = load_spec(shipped_spec_path())


class Exploding:
    def reset(self) -> None:
        pass

    def step(self, frame: object) -> Verdict:
        raise RuntimeError("CUDA out of memory")


def test_a_raising_monitor_becomes_a_recorded_fail_safe_fault() -> None:
    enforcer = Enforcer(compile_spec(SPEC), bands=SPEC.signals["novelty"].resolve())
    guard = Guard(Exploding(), enforcer)
    out = guard.step(frame=None, command=(0.1, 0.9, 0.0), speed=12.0)
    assert out.verdict.fault and "CUDA out of memory" in out.verdict.reason
    assert out.decision.state == "L3" and out.command.throttle == 0.0
    assert enforcer.audit.records[-1].fault


def test_guard_is_transparent_with_a_quiet_monitor() -> None:
    class Quiet:
        def reset(self) -> None:
            pass

        def step(self, frame: object) -> Verdict:
            return Verdict(zone=0, score=0.0, error=0.0)

    guard = Guard(Quiet(), Enforcer(compile_spec(SPEC)))
    for _ in range(50):
        assert guard.step(None, (0.2, 0.7, 0.0), 10.0).command == (0.2, 0.7, 0.0)


def test_importing_the_adapters_loads_neither_numpy_nor_gymnasium() -> None:
    code = (
        "import sys, deepguard.enforcer.adapters, deepguard.enforcer; "
        "assert 'gymnasium' not in sys.modules and 'numpy' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_the_gymnasium_wrapper_loads_gymnasium_on_first_access() -> None:
    pytest.importorskip("gymnasium")
    code = (
        "import sys, deepguard.enforcer as e; "
        "assert 'gymnasium' not in sys.modules; "
        "from deepguard.enforcer import GuardedEnv; "
        "from deepguard.enforcer.gym import GuardedEnv as G; "
        "assert GuardedEnv is G and 'gymnasium' in sys.modules; "
        "assert GuardedEnv.__module__ == 'deepguard.enforcer.gym'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_an_unknown_enforcer_attribute_is_an_attribute_error() -> None:
    import deepguard.enforcer

    with pytest.raises(AttributeError):
        deepguard.enforcer.GuardedEnvironment  # noqa: B018


def test_score_async_gives_step_s_verdicts_in_order_and_faults_a_raising_monitor() -> None:
    """Scoring on the guard's own thread while the ADS runs changes nothing but the timing."""
    from deepguard.enforcer import Enforcer, Guard, compile_spec
    from deepguard.specs import Verdict, load_spec, shipped_spec_path

    class Counting:  # a stateful monitor: its verdict depends on how many frames it has seen
        def __init__(self) -> None:
            self.seen = 0

        def reset(self) -> None:
            self.seen = 0

        def step(self, frame: object) -> Verdict:
            if frame == "boom":
                raise RuntimeError("camera unplugged")
            self.seen += 1
            return Verdict(zone=min(self.seen // 3, 4), score=0.0, error=0.0)

    spec = load_spec(shipped_spec_path())
    frames = [0, 1, 2, 3, "boom", 5, 6, 7, 8, 9, 10, 11, 12]
    sync = Guard(Counting(), Enforcer(compile_spec(spec)))
    expected = [sync.step(f, (0.0, 0.6, 0.0), speed=10.0) for f in frames]
    guard = Guard(Counting(), Enforcer(compile_spec(spec)))
    got = []
    for f in frames:
        pending = guard.score_async(f)
        got.append(guard.decide(pending.result(), (0.0, 0.6, 0.0), speed=10.0))
    guard.close()
    assert [g.decision for g in got] == [e.decision for e in expected]
    assert got[4].decision.fault and "camera unplugged" in got[4].verdict.reason


def test_the_enforcer_package_imports_no_package_above_it_even_inside_functions() -> None:
    """No cycle through the enforcer: it imports none of the packages above it (monitors,
    proofs, testbed) at any depth (the benchmark that times monitors and the loop is a program
    of benchmarks/). Its CLI's stand-alone ``main`` borrows the facade's runner."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "enforcer"
    found = set()
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and not node.level:
                names = [node.module or ""]
            found |= {n.split(".")[1] for n in names if n.startswith("deepguard.")}
    assert found <= {"specs", "cli"}
    assert not (root / "bench.py").exists()


def test_deepguard_bench_runs_the_benchmark_program_of_the_checkout() -> None:
    from pathlib import Path

    from deepguard.enforcer.cli import bench_program

    root = Path(__file__).resolve().parents[1]
    assert bench_program(root) == root / "benchmarks" / "bench_guard.py"
    done = subprocess.run(
        [sys.executable, str(bench_program(root)), "--help"], capture_output=True, text=True
    )
    assert done.returncode == 0 and "--quick" in done.stdout
