"""Bad input never raises: each row of the runtime's bad-input table is a fault (the fail-safe
band, O′ restricted), audited with a bounded reason; the fast path stays for good input."""

from __future__ import annotations

import math
import subprocess
import sys
from collections.abc import Mapping
from fractions import Fraction

import numpy as np
import pytest

from deepguard.enforcer import AuditLog, Command, Enforcer, compile_spec
from deepguard.enforcer.runtime import FAIL_SAFE_COMMAND, MAX_NOTE_CHARS
from deepguard.specs import Verdict, load_spec, shipped_spec_path

SPEC = load_spec(shipped_spec_path())
AUTOMATON = compile_spec(SPEC)
BANDS = SPEC.signals["novelty"].resolve()
EMERGENCY = SPEC.actions["emergency_brake"].min_brake
GOOD = (0.1, 0.8, 0.0)


def fresh(**audit: object) -> Enforcer:
    return Enforcer(AUTOMATON, bands=BANDS, audit=AuditLog(**audit))  # type: ignore[arg-type]


def assert_fail_safe(enforcer: Enforcer, decision, words: str) -> None:  # noqa: ANN001
    """The fault band (B3 here) in force: no throttle, emergency brake, audited, reason given."""
    assert decision.fault
    assert decision.state == "L3"
    assert decision.command.throttle == 0.0 and decision.command.brake >= EMERGENCY
    assert enforcer.audit.records[-1] is decision
    assert words in decision.reason, decision.reason


class RaisingFloat:
    def __float__(self) -> float:
        raise RuntimeError("sensor bus down")


class RaisingRepr:
    def __repr__(self) -> str:
        raise RuntimeError("no repr")


@pytest.mark.parametrize(
    ("verdict", "words"),
    [
        (np.array(0.06), "ndarray"),
        (np.array([0.01, 0.02]), "ndarray"),
        (np.bool_(True), "bool"),
        (True, "bool"),
        (RaisingFloat(), "RaisingFloat"),
        (RaisingRepr(), "RaisingRepr"),
        (10**400, "out of range"),
        (-1, "out of range"),
        (np.float32("nan"), "non-finite"),
        (Verdict(zone=True, score=0.1, error=0.1), "bool"),
        (Verdict(zone=1.0, score=0.1, error=0.1), "float"),  # type: ignore[arg-type]
        (Verdict(zone=1, score=0.1, error=0.1, fault=np.array([1, 0])), "unusable verdict"),  # type: ignore[arg-type]
        (Verdict.faulted("x" * 100_000), "xxx"),
    ],
)
def test_unusable_verdicts_are_faults(verdict: object, words: str) -> None:
    enforcer = fresh()
    decision = enforcer.step(verdict, GOOD, 10.0)  # type: ignore[arg-type]
    assert_fail_safe(enforcer, decision, words)
    assert len(decision.reason) < 200 + MAX_NOTE_CHARS


@pytest.mark.parametrize(
    ("verdict", "zone"),
    [(np.float32(0.06), 3), (np.float64(0.01), 0), (np.int64(2), 2), (Fraction(1, 100), 0)],
)
def test_numpy_and_other_real_scalars_are_read_as_scores_or_indices(
    verdict: object, zone: int
) -> None:
    decision = fresh().step(verdict, GOOD, 10.0)  # type: ignore[arg-type]
    assert not decision.fault and decision.band == f"novelty={BANDS.zones[zone]}"


@pytest.mark.parametrize(
    ("speed", "words"),
    [
        (None, "unusable speed"),
        ("3.0", "unusable speed"),
        (math.nan, "unusable speed nan"),
        (math.inf, "unusable speed inf"),
        (-0.5, "negative speed"),
        (10**400, "unusable speed"),
        (np.array([1.0]), "unusable speed"),
        (True, "unusable speed"),
        (RaisingFloat(), "unusable speed"),
    ],
)
def test_unusable_speeds_are_faults_and_count_as_moving(speed: object, words: str) -> None:
    enforcer = fresh()
    decision = enforcer.step(0.0, GOOD, speed)  # type: ignore[arg-type]
    assert_fail_safe(enforcer, decision, words)
    # moving: a stopped car at the fault band would be handed over; a car of unknown speed is not
    assert not decision.handover and decision.mode == "auto"
    stopped = fresh().step(0.0, GOOD, 0.0)
    assert not stopped.fault


def test_a_nan_speed_never_lets_a_stopped_state_hand_over_early() -> None:
    enforcer = fresh()
    enforcer.step(0.09, GOOD, 10.0)
    for _ in range(20):
        decision = enforcer.step(0.09, GOOD, math.nan)
        assert decision.state == "L3" and not decision.handover


@pytest.mark.parametrize(
    ("command", "words"),
    [
        ((0.0, 10**400, 0.0), "malformed command"),
        ((0.0, "0.5", 0.0), "malformed command"),
        ("123", "malformed command"),
        ((0.0, True, 0.0), "malformed command"),
        ((0.0, RaisingFloat(), 0.0), "malformed command"),
        (np.array([[0.0, 0.5, 0.0]]), "malformed command"),
        ({1.0, 2.0, 3.0, 4.0}, "malformed command"),
        ((0.0, math.nan, 0.0), "non-finite command"),
        ((0.0, 0.5, -math.inf), "non-finite command"),
        (list(range(200_000)), "malformed command [0, 1, 2, 3, ...]"),
    ],
)
def test_unusable_commands_give_the_fail_safe_command(command: object, words: str) -> None:
    enforcer = fresh()
    decision = enforcer.step(0.0, command, 10.0)  # type: ignore[arg-type]
    assert_fail_safe(enforcer, decision, words)
    assert decision.command == FAIL_SAFE_COMMAND
    assert len(decision.reason) < 200 + MAX_NOTE_CHARS  # a 200k-item command: a short reason


def test_numpy_commands_are_read_exactly() -> None:
    for command in (np.array([0.1, 0.5, 0.0]), np.array([0.1, 0.5, 0.0], np.float32), [0, 1, 0]):
        decision = fresh().step(0.0, command, 10.0)  # type: ignore[arg-type]
        assert not decision.fault
        assert decision.command == Command(*(float(x) for x in command))


@pytest.mark.parametrize("human", [["takeover"], {"a": 1}, np.array(["none"]), None, "wave", 1])
def test_unknown_or_unhashable_human_events_are_faults(human: object) -> None:
    enforcer = fresh()
    decision = enforcer.step(0.0, GOOD, 10.0, human=human)  # type: ignore[arg-type]
    assert_fail_safe(enforcer, decision, "unknown human event")


def test_several_faults_in_one_step_are_all_named() -> None:
    decision = fresh().step(None, (0.0, math.nan, 0.0), -1.0, human="wave")
    for words in ("no verdict", "non-finite command", "negative speed", "wave"):
        assert words in decision.reason


class BrokenSink:
    def write(self, text: str) -> int:
        raise OSError(28, "No space left on device")

    def flush(self) -> None:  # pragma: no cover - never reached
        pass


def test_a_failing_sink_never_costs_the_decision() -> None:
    seen: list[tuple[BaseException, object]] = []
    audit = AuditLog(BrokenSink(), on_sink_error=lambda exc, d: seen.append((exc, d)))  # type: ignore[arg-type]
    enforcer = Enforcer(AUTOMATON, bands=BANDS, audit=audit)
    decision = enforcer.step(0.09, GOOD, 10.0)  # escalation: the sink raises, O′ survives
    assert decision.command == Command(0.1, 0.0, EMERGENCY)
    assert enforcer.state == "L3" and audit.records[-1] is decision
    assert audit.sink_failures == 2  # the open header and the decision
    assert isinstance(audit.last_sink_error, OSError)
    assert seen[-1][1] is decision and seen[0][1] is None


def test_a_raising_error_handler_is_contained() -> None:
    def handler(exc: BaseException, decision: object) -> None:
        raise RuntimeError("handler bug")

    audit = AuditLog(BrokenSink(), on_sink_error=handler)  # type: ignore[arg-type]
    decision = Enforcer(AUTOMATON, bands=BANDS, audit=audit).step(0.09, GOOD, 10.0)
    assert decision.state == "L3" and audit.sink_failures == 2


def test_a_custom_audit_object_that_raises_is_counted() -> None:
    class Exploding(AuditLog):
        def append(self, decision, escalated=False):  # noqa: ANN001, ANN202
            raise RuntimeError("boom")

    enforcer = Enforcer(AUTOMATON, bands=BANDS, audit=Exploding())
    assert enforcer.step(0.09, GOOD, 10.0).state == "L3"
    assert enforcer.audit_errors == 1


def test_the_enforcer_imports_no_numpy() -> None:
    code = (
        "import sys, deepguard.enforcer, deepguard.specs; "
        "from deepguard.enforcer import Enforcer, compile_spec; "
        "from deepguard.specs import load_spec, shipped_spec_path; "
        "s = load_spec(shipped_spec_path()); "
        "e = Enforcer(compile_spec(s), bands=s.signals[\"novelty\"].resolve()); "
        "e.step(None, 'x', None, human=[]); e.step(0.01, (0, 0, 0), 1.0); "
        "print(sorted(m for m in ('numpy', 'torch', 'gymnasium') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_well_formed_steps_stay_fast() -> None:
    """A loose guard against losing the flat-table fast path (the target is 2 µs median)."""
    import time

    enforcer = fresh()
    per_step = []
    for _ in range(5):
        t0 = time.perf_counter()
        for i in range(2000):
            enforcer.step(0.01 if i % 3 else 0.06, GOOD, 8.0)
        per_step.append((time.perf_counter() - t0) / 2000)
    assert sorted(per_step)[2] < 20e-6  # 10x the target: fails only if the fast path is gone


# -- mappings of signals that misbehave (a sensor bus timing out): a fault, never a raise ------
class _BusTimeout(Mapping):
    def __getitem__(self, key: object) -> object:
        raise TimeoutError("sensor bus")

    def __iter__(self):  # noqa: ANN204
        raise TimeoutError("sensor bus")

    def __len__(self) -> int:
        return -1


class _RaisingKey(str):
    def __eq__(self, other: object) -> bool:
        raise RuntimeError("key __eq__")

    def __hash__(self) -> int:
        return hash("novelty")


class _ArrayKey:
    def __eq__(self, other: object) -> object:
        return np.array([True, False])

    def __hash__(self) -> int:
        return 1


class _RaisingFault:
    zone = 1

    @property
    def fault(self) -> bool:
        raise RuntimeError("fault flag unreadable")


@pytest.mark.parametrize(
    "verdicts",
    [
        _BusTimeout(),
        {_RaisingKey("novelty"): 0.0, "uncertainty": 0.0},
        {_ArrayKey(): 1, "novelty": 0.0, "uncertainty": 0.1},
        {"novelty": _RaisingFault(), "uncertainty": 0.1},
    ],
    ids=["mapping-raises", "key-eq-raises", "key-eq-array", "fault-flag-raises"],
)
def test_a_misbehaving_signal_mapping_is_a_recorded_fault(verdicts: object) -> None:
    from pathlib import Path

    two = compile_spec(load_spec(Path(__file__).parents[1] / "examples/specs/v2-two-signals.yaml"))
    enforcer = Enforcer(two)
    decision = enforcer.step(verdicts, GOOD, 10.0)
    assert decision.fault and decision.state == "stop" and decision.command.throttle == 0.0
    assert enforcer.audit.records[-1] is decision
