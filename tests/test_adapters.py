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
    enforcer = Enforcer(compile_spec(SPEC), bands=SPEC.bands.resolve())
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
