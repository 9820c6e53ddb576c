"""``Enforcer(..., backend="c")``: the generated C enforcer behind the Python API decides every
step exactly as the Python runtime does — the same ``Decision`` (fields and types), the same
faults and notes, the same audit records and hand-over fields — on well-formed and on hostile
input, for the shipped guards and the v2 examples."""

from __future__ import annotations

import math
import random
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deepguard.enforcer import AuditLog, Enforcer, EnforcerError, compile_spec, native
from deepguard.enforcer.edits import Command
from deepguard.proofs.strategies import guard_specs
from deepguard.specs import Verdict, load_spec, shipped_spec_path

pytestmark = pytest.mark.skipif(
    native.native_available() is not None, reason=f"{native.native_available()}"
)
EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "specs"
PAPER = load_spec(shipped_spec_path())
PAPER_BANDS = PAPER.signals["novelty"].resolve()


class RaisingFloat:
    def __float__(self) -> float:
        raise RuntimeError("sensor bus down")

    def __repr__(self) -> str:
        return "RaisingFloat()"


class RaisingKey(str):
    """A mapping key that collides with a signal's name and whose comparison raises."""

    def __new__(cls, collides_with: str) -> RaisingKey:
        key = super().__new__(cls, "bus")
        key.collides_with = collides_with
        return key

    def __eq__(self, other: object) -> bool:
        raise TimeoutError("bus")

    def __hash__(self) -> int:
        return hash(self.collides_with)


# what a loop can send: well-formed and hostile values of each input
SCORES = [0.0, 0.01, 0.05, 0.0525, 0.057, 0.063, 0.08, 0.3, 1e300]
ODD_VERDICTS = [
    math.nan,
    -math.inf,
    None,
    True,
    "B2",
    "B9",
    "N",
    3,
    -1,
    10**400,
    np.float64(0.06),
    np.float32(0.01),
    Fraction(1, 100),
    [0.01],
    RaisingFloat(),
    Verdict(zone=1, score=0.05, error=0.05),
    Verdict.faulted("camera dead"),
]
COMMANDS = [
    (0.0, 0.9, 0.0),
    [0.3, 0.5, 0.1],
    Command(0.1, 0.7, 0.0),
    (0.2, 5.0, -3.0),
    (-1, 1, 0),
    np.array([0.1, 0.4, 0.0]),
    (np.float64(0.1), 0.5, 0.0),
    (0.0, math.nan, 0.0),
    "gas",
    None,
    (0.0, 0.5),
    (0.0, True, 0.0),
    {1.0, 2.0, 3.0},
    (0.0, RaisingFloat(), 0.0),
    (0.0, 10**400, 0.0),
]
SPEEDS = [
    0.0,
    0.3,
    0.5,
    0.9,
    1.0,
    1.5,
    8.0,
    12.0,
    8,
    np.float32(3.0),
    Fraction(1, 3),
    math.nan,
    math.inf,
    -0.5,
    None,
    "3",
    RaisingFloat(),
]
HUMANS = ["none", "none", "none", "takeover", "reengage", "wave", None, ["takeover"], 1]


def _pair(spec: Any, bands: Any = None) -> tuple[Enforcer, Enforcer]:
    automaton = compile_spec(spec)
    return Enforcer(automaton, bands=bands), Enforcer(automaton, bands=bands, backend="c")


def _bands_of(spec: Any) -> dict[str, Any]:
    """Resolved cut points for every signal (far-scale ones at a made-up θ)."""
    return {
        name: signal.resolve((lambda far: -math.log(far) / 60) if signal.scale == "far" else None)
        for name, signal in spec.signals.items()
    }


def _verdicts(rng: random.Random, names: tuple[str, ...]) -> Any:
    """Mostly well-formed raw scores (the hot path), sometimes anything."""
    roll = rng.random()
    if len(names) == 1 and roll < 0.6:
        return rng.choice(SCORES)
    if roll < 0.8:
        return {n: rng.choice(SCORES) for n in names}
    if roll < 0.9:
        got: dict[Any, Any] = {n: rng.choice(SCORES + ODD_VERDICTS) for n in names}
        if rng.random() < 0.3:
            got.pop(rng.choice(names))
        if rng.random() < 0.2:
            got["unknown"] = 0.01
        if rng.random() < 0.1:
            got.pop(names[0], None)
            got[RaisingKey(names[0])] = 0.01
        return got
    return rng.choice(ODD_VERDICTS)


def assert_same(python: Enforcer, c: Enforcer, args: tuple[Any, ...]) -> None:
    expected, got = python.step(*args), c.step(*args)
    assert got == expected, args
    assert type(got) is type(expected) and type(got.command) is type(expected.command)
    assert [type(x) for x in got] == [type(x) for x in expected], args
    assert (c.state, c.level, c.mode) == (python.state, python.level, python.mode)


def _differential(spec: Any, steps: int, seed: int, bands: Any = None) -> None:
    python, c = _pair(spec, bands)
    names = tuple(spec.signal_names)
    rng = random.Random(seed)
    for i in range(steps):
        if i % 5000 == 4999:
            python.reset(), c.reset()
        args = (_verdicts(rng, names), rng.choice(COMMANDS), rng.choice(SPEEDS))
        human = rng.choice(HUMANS)
        assert_same(python, c, args if human == "none" and rng.random() < 0.5 else (*args, human))
    assert list(c.audit.records) == list(python.audit.records)
    counters = ("last_seq", "intervention_count", "fault_count", "escalation_count")
    for counter in (*counters, "handover_count"):
        assert getattr(c.audit, counter) == getattr(python.audit, counter), counter


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy overflow while describing junk
def test_the_c_backend_decides_every_hostile_step_of_the_paper_guard_as_python() -> None:
    _differential(PAPER, 60_000, seed=1, bands=PAPER_BANDS)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize(
    "name",
    ["deepguard-calibrated", "deepguard-aware", "v2-two-signals", "v2-speed-dependent"],
)
def test_the_c_backend_decides_as_python_on_every_shipped_and_example_guard(name: str) -> None:
    path = EXAMPLES / f"{name}.yaml"
    spec = load_spec(path if path.is_file() else shipped_spec_path(name))
    _differential(spec, 15_000, seed=2, bands=_bands_of(spec))


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(guard_specs(), st.integers(0, 2**16))
def test_the_c_backend_decides_as_python_on_drawn_guards(spec: Any, seed: int) -> None:
    _differential(spec, 1_500, seed=seed)


def test_a_raising_audit_object_is_counted_and_the_decision_returned() -> None:
    class Broken:
        def append(self, decision: Any, escalated: bool = False) -> int:
            raise OSError("disk full")

    automaton = compile_spec(PAPER)
    c = Enforcer(automaton, bands=PAPER_BANDS, audit=Broken(), backend="c")  # type: ignore[arg-type]
    decision = c.step(0.09, (0.1, 0.7, 0.0), 8.0)
    assert decision.intervened and decision.command.brake == 0.8
    assert c.audit_errors == 1
    c.audit = AuditLog()  # a new log is the one the C step appends to
    c.step(0.09, (0.1, 0.7, 0.0), 8.0)
    assert len(c.audit) == 1 and c.audit_errors == 1


def test_the_step_takes_keywords_and_reset_starts_over() -> None:
    python, c = _pair(PAPER, PAPER_BANDS)
    for enforcer in (python, c):
        enforcer.step(0.09, (0.1, 0.7, 0.0), 8.0)
        keyworded = enforcer.step(verdicts=0.09, command=(0.1, 0.7, 0.0), speed=8.0, human="none")
        assert keyworded.step == 1 and enforcer.level == 3
        enforcer.reset()
        assert enforcer.state == "NOMINAL" and enforcer.step(0.01, (0, 0, 0), 0.0).step == 0
    with pytest.raises(TypeError):
        c.step(0.01, (0.0, 0.0, 0.0))
    with pytest.raises(TypeError):
        c.step(0.01, (0.0, 0.0, 0.0), 1.0, sped=2.0)


def test_unknown_backends_and_missing_compilers_are_named(monkeypatch) -> None:
    automaton = compile_spec(PAPER)
    with pytest.raises(EnforcerError, match="unknown enforcer backend 'rust'"):
        Enforcer(automaton, backend="rust")  # type: ignore[arg-type]
    monkeypatch.setattr(native, "native_available", lambda: "no C compiler (cc/gcc) found")
    with pytest.raises(EnforcerError, match="cannot be built: no C compiler"):
        Enforcer(automaton, backend="c")
