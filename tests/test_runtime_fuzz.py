"""Fuzzing ``Enforcer.step`` with arbitrary input: it never raises, O′ never has more throttle
or less brake than a valid O, an invalid O gives the fail-safe command, and every input that is
not well-formed is an audited fault."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deepguard.enforcer import Enforcer, compile_spec
from deepguard.enforcer.runtime import FAIL_SAFE_COMMAND
from deepguard.specs import Verdict, load_spec, shipped_spec_path

SPEC = load_spec(shipped_spec_path())
AUTOMATON = compile_spec(SPEC)
BANDS = SPEC.signals["novelty"].resolve()
N_ZONES = len(BANDS.zones)


class RaisingFloat:
    def __float__(self) -> float:
        raise ZeroDivisionError("bad sensor")

    def __index__(self) -> int:
        raise ZeroDivisionError("bad sensor")

    def __repr__(self) -> str:  # a raising __repr__ is covered in test_runtime_faults
        return "RaisingFloat()"


class Unhashable(list):
    pass


HUMAN_EVENTS = ("none", "takeover", "reengage")
finite = st.floats(allow_nan=False, allow_infinity=False)
# anything but a usable number: the menagerie a hostile or buggy loop can send
junk = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=5).filter(lambda s: s not in BANDS.zones and s not in HUMAN_EVENTS),
    st.binary(max_size=3),
    st.floats(allow_nan=True, allow_infinity=True).filter(lambda x: not math.isfinite(x)),
    st.integers(min_value=10**309, max_value=10**400),
    st.just(RaisingFloat()),
    st.builds(Unhashable, st.lists(st.integers(), max_size=3)),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=2),
    finite.map(lambda x: np.array(x)),
    st.lists(finite, min_size=1, max_size=4).map(np.array),
    st.just(np.float32("nan")),
    st.just(np.bool_(False)),
    st.just(object()),
)

# (value, usable?) pairs
good_verdicts = st.one_of(
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0).map(np.float32),
    st.floats(-1e300, 1e300),
    st.integers(0, N_ZONES - 1),
    st.integers(0, N_ZONES - 1).map(np.int64),
    st.sampled_from(BANDS.zones),
    st.builds(
        Verdict, st.integers(0, N_ZONES - 1), finite, finite, st.just(False), st.text(max_size=3)
    ),
).map(lambda v: (v, True))
bad_verdicts = st.one_of(
    junk,
    st.integers().filter(lambda i: not 0 <= i < N_ZONES),
    st.text(min_size=1).filter(lambda s: s not in BANDS.zones),
    st.builds(Verdict.faulted, st.text()),
    st.builds(Verdict, st.one_of(junk, st.integers(N_ZONES, 10**30)), finite, finite),
).map(lambda v: (v, False))

valid_numbers = st.one_of(
    finite,
    st.integers(-(10**300), 10**300),
    finite.map(np.float64),
    st.floats(-1e30, 1e30).map(np.float32),
)
good_commands = st.one_of(
    st.tuples(valid_numbers, valid_numbers, valid_numbers),
    st.lists(valid_numbers, min_size=3, max_size=3),
    st.lists(finite, min_size=3, max_size=3).map(np.array),
).map(lambda c: (c, True))
bad_commands = (
    st.one_of(
        junk,
        st.lists(valid_numbers, max_size=6),
        st.lists(st.one_of(valid_numbers, junk), min_size=3, max_size=3),
        st.lists(valid_numbers, min_size=3, max_size=3).map(set),
        st.lists(valid_numbers, min_size=3, max_size=3).map(lambda c: dict.fromkeys(c)),
        st.lists(st.one_of(valid_numbers, junk), min_size=3, max_size=3).map(tuple),
    )
    .filter(lambda c: not _is_command(c))
    .map(lambda c: (c, False))
)

good_speeds = st.one_of(
    st.floats(0.0, 1e300), st.integers(0, 10**300), st.floats(0, 50).map(np.float32)
).map(lambda s: (s, True))
bad_speeds = st.one_of(junk, st.floats(max_value=-1e-300), st.integers(max_value=-1)).map(
    lambda s: (s, False)
)
good_humans = st.sampled_from(["none", "takeover", "reengage"]).map(lambda h: (h, True))
bad_humans = st.one_of(junk, st.text().filter(lambda h: h not in HUMAN_EVENTS))


def _is_command(c: Any) -> bool:
    """The test's own definition of a valid command: an ordered sequence of three numbers."""
    if isinstance(c, np.ndarray) and c.ndim != 1:
        return False
    if not isinstance(c, (list, tuple, np.ndarray)) or len(c) != 3:
        return False
    return all(_is_number(x) for x in c)


def _is_number(x: Any) -> bool:
    """A usable command item: a finite real scalar that is not a bool."""
    if isinstance(x, (bool, np.bool_, str, bytes)) or isinstance(x, np.ndarray):
        return False
    if not isinstance(x, (int, float, np.floating, np.integer)):
        return False
    try:
        return math.isfinite(float(x))
    except OverflowError:
        return False


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy overflow while describing junk
@settings(max_examples=300)
@given(
    st.lists(
        st.tuples(
            good_verdicts | bad_verdicts,
            good_commands | bad_commands,
            good_speeds | bad_speeds,
            good_humans | bad_humans.map(lambda h: (h, False)),
        ),
        min_size=1,
        max_size=12,
    )
)
def test_step_never_raises_and_only_restricts(trace: list) -> None:
    enforcer = Enforcer(AUTOMATON, bands=BANDS)
    for (verdict, v_ok), (command, c_ok), (speed, s_ok), (human, h_ok) in trace:
        decision = enforcer.step(verdict, command, speed, human)
        out = decision.command
        assert all(type(x) is float and math.isfinite(x) for x in out)
        if c_ok:
            steer, throttle, brake = (float(x) for x in command)
            assert out.steer == steer
            assert out.throttle <= throttle
            assert out.brake >= brake
        else:
            assert out == FAIL_SAFE_COMMAND
        if v_ok and c_ok and s_ok and h_ok:
            assert not decision.fault
        else:
            assert decision.fault
            assert enforcer.audit.records[-1] is decision
            assert "[" in decision.reason  # the note saying what was wrong
            assert len(decision.reason) < 600
