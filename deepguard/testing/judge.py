"""The judge: what the spec's own semantics ask of every step of a run, and the violations of
the runtime properties (:data:`PROPERTIES`) in what a guard returned (:mod:`deepguard.testing`).

>>> sorted(PROPERTIES)[:3]
['dwell', 'fail_safe', 'handover']
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from deepguard.enforcer import IDENTITY, Automaton, Command, Edit  # noqa: F401 - doctests
from deepguard.specs import GuardSpec, ResolvedBands

from .inputs import GuardView, StepInput, Violation, as_automaton, guard_view, read_symbol

#: The runtime properties, each with the catalogue entries it samples (docs/properties.md).
PROPERTIES: dict[str, str] = {
    "restriction": "O' only restricts O: steering untouched, never more throttle, never less "
    "brake (formal model §4; restrictiveness)",
    "transparency": "from a fresh guard, while every signal is nominal and none is faulted, "
    "O' == O exactly (transparency)",
    "reaction": "a demanded level applies within the spec's bounds: the top level's braking and "
    "every level above the first in the step it is demanded, the first level after at most "
    "warning_after self-healing steps (level_response, actions_applied, bounded_healing, "
    "same_step_reaction, outcome_safety)",
    "dwell": "an active level holds: it is not lowered while a level is demanded, it is left "
    "only after its recover_after calm steps, and the top level stays until the car stops and a "
    "human acts (no_deescalation_under_anomaly, recovery_dwell, handover_exit)",
    "fail_safe": "a step with a faulted signal gives throttle 0 and brake >= the emergency "
    "floor unless the human has the car (fail_safe_fault, outcome_safety)",
    "takeover": "after a takeover O' == O until the human re-engages on a calm input "
    "(takeover_honoured, manual_only_by_takeover)",
    "handover": "the top level requests the hand-over once the car is stopped and holds it "
    "until a human event (safe_disengagement; judged when the step returns a Decision)",
}


# -- the judge ----------------------------------------------------------------------------------
class _Expect(NamedTuple):
    """What the spec's semantics ask of one step's output."""

    mode: str  # auto, manual, disengaged (after the step)
    level: int  # level in force after the step (0: none)
    edit: Edit  # the least restriction O' must show
    prop: str  # the property that asks for it: reaction, dwell, takeover, "" (nothing)
    why: str


class _Model:
    """The spec's transition function at the level of detail the properties need
    (docs/formal-model.md §3.3, without overrides): mode, level, self-healing and calm counters.
    """

    def __init__(self, guard: GuardView) -> None:
        self.g = guard
        spec = guard.spec
        self.top = len(spec.levels)
        self.names = tuple(lv.name for lv in spec.levels)
        self.heal_bound = spec.heal_steps()
        self.forget = spec.heal_forget()
        self.heal_calm = 0  # calm steps since the self-healing episode's last anomaly
        self.recover = {n: spec.recover_bound(n) for n in range(1, self.top)}
        self.disengages = "safe_disengagement" in spec.levels[-1].actions
        self.mode, self.level, self.heal, self.calm = "auto", 0, 0, 0

    def step(self, index: int) -> _Expect:
        g, sym = self.g, self.g.automaton.alphabet[index]
        d = g.demand[index]
        asked = f"demand {self.names[d - 1]}" if d else "no demand"
        before = self.level
        if sym.human == "takeover":
            self.mode, self.level, self.heal, self.calm = "manual", 0, 0, 0
            return _Expect("manual", 0, IDENTITY, "takeover", "takeover: the human drives")
        if self.mode != "auto":
            if sym.human == "reengage" and d == 0:
                self.mode, self.level = "auto", 0
                return _Expect("auto", 0, IDENTITY, "", "re-engaged")
            if self.mode == "manual":
                return _Expect("manual", 0, IDENTITY, "takeover", f"MANUAL ({asked})")
            return self._edit(self.top, sym.speed, "dwell", "DISENGAGED until a human event")
        if self.level == self.top:
            if sym.stopped and self.disengages:
                self.mode = "disengaged"
                why = f"the car stopped in {self.names[-1]}: DISENGAGED"
                return self._edit(self.top, sym.speed, "dwell", why)
            return self._edit(self.top, sym.speed, "dwell", f"{self.names[-1]} is latched")
        if d >= 1:
            n = max(d, self.level)
            healing = self.level == 0 and self.heal_bound > 0 and n == 1
            if healing and not g.no_heal[index] and self.heal < self.heal_bound:
                self.heal, self.heal_calm = self.heal + 1, 0
                return _Expect("auto", 0, IDENTITY, "", f"{asked}: heal {self.heal}")
            healed, self.level, self.heal, self.calm = self.heal, n, 0, 0
            if n > d:
                return self._edit(n, sym.speed, "dwell", f"{asked}: {self.names[n - 1]} holds")
            why = asked + (f" after {healed} self-healing steps" if healed else "")
            return self._edit(n, sym.speed, "reaction", why)
        if self.level == 0:
            return self._calm_while_nominal(sym)
        bound = self.recover[before]
        self.calm += 1
        if bound is not None and self.calm >= bound:
            self.level, self.calm = 0, 0
            return _Expect("auto", 0, IDENTITY, "", f"recovered after {bound} calm steps")
        held = "latched" if bound is None else f"calm step {self.calm} of {bound}"
        return self._edit(before, sym.speed, "dwell", f"{self.names[before - 1]} holds: {held}")

    def _calm_while_nominal(self, sym: Any) -> _Expect:
        """A step that demands nothing at level 0: a self-healing episode forgets its count
        only after ``recover_after`` calm steps (a fault that demands nothing does not count)."""
        if self.heal and not any(sym.faults):
            self.heal_calm += 1
            if self.heal_calm >= self.forget:
                self.heal, self.heal_calm = 0, 0
        why = f"nominal (self-healing count {self.heal} kept)" if self.heal else "nominal"
        return _Expect("auto", 0, IDENTITY, "", why)

    def _edit(self, n: int, zone: int, prop: str, why: str) -> _Expect:
        edit = self.g.edits[n, zone]
        if self.mode == "disengaged":
            edit = edit._replace(handover=True)
        if n == self.top:
            edit = edit.join(self.g.brake)
        return _Expect(self.mode, n, edit, prop, why)


def read_output(result: Any) -> tuple[tuple[float, float, float] | None, Any, Any]:
    """(O′, warning flag, hand-over flag) of what a step returned (flags ``None`` if absent)."""
    command = getattr(result, "command", result)
    try:
        values = tuple(float(x) for x in command)
    except Exception:  # noqa: BLE001 - whatever the wrapper returned
        values = ()
    ok = len(values) == 3 and all(math.isfinite(x) for x in values)
    return (
        (values if ok else None),
        getattr(result, "warning", None),
        getattr(result, "handover", None),
    )


def show_number(x: float) -> str:
    """``x`` in at most six significant digits, or in full where those would round it."""
    text = f"{x:.6g}"
    return text if float(text) == x else repr(x)


def show_command(c: Sequence[float] | None) -> str:
    return "unreadable" if c is None else "(" + ", ".join(show_number(x) for x in c) + ")"


@dataclass
class StepRecord:
    """One judged step, for the trace print."""

    inputs: StepInput
    symbol: int
    result: Any
    expect: _Expect
    needs: str = ""


def judge_trace(
    spec: GuardSpec | Automaton | str | Path,
    trace: Sequence[StepInput],
    outputs: Sequence[Any],
    *,
    properties: Iterable[str] = PROPERTIES,
    bands: Mapping[str, ResolvedBands] | ResolvedBands | None = None,
) -> list[Violation]:
    """The violations of ``properties`` in one run from a fresh guard: ``outputs[i]`` is what
    the guard returned on ``trace[i]`` (O′, or a ``Decision``). Deterministic, no hypothesis.

    >>> a = as_automaton("deepguard")
    >>> step = StepInput({"novelty": "B3"}, Command(0.1, 0.9, 0.0), 8.0)
    >>> judge_trace(a, [step], [Command(0.1, 0.0, 0.8)])
    []
    >>> [v.property for v in judge_trace(a, [step], [Command(0.1, 0.9, 0.0)])]
    ['reaction']
    """
    return judge_run(guard_view(as_automaton(spec), bands), trace, outputs, properties)[0]


Fail = Callable[[str, int, str], None]


def judge_run(
    guard: GuardView, trace: Sequence[StepInput], outputs: Sequence[Any], properties: Iterable[str]
) -> tuple[list[Violation], list[StepRecord]]:
    """The violations of ``properties`` in the run ``outputs`` of ``trace`` and the judged
    steps (for the trace print)."""
    wanted = set(properties)
    unknown = wanted - set(PROPERTIES)
    if unknown:
        raise ValueError(f"unknown properties {sorted(unknown)}; known: {', '.join(PROPERTIES)}")
    a, model = guard.automaton, _Model(guard)
    found: list[Violation] = []
    records: list[StepRecord] = []
    nominal_so_far = True

    def fail(prop: str, step: int, message: str) -> None:
        if prop in wanted:
            found.append(Violation(prop, step, message))

    for i, (inputs, result) in enumerate(zip(trace, outputs)):
        index = read_symbol(guard, inputs)
        sym = a.alphabet[index]
        expect = model.step(index)
        record = StepRecord(inputs, index, result, expect)
        records.append(record)
        nominal_so_far = nominal_so_far and not sym.fault and not any(sym.bands)
        fail_safe = sym.fault and expect.mode != "manual"
        needs = expect.edit.join(guard.brake) if fail_safe else expect.edit
        if (nominal_so_far and "transparency" in wanted) or expect.prop == "takeover":
            record.needs = "O' = O"
        else:
            record.needs = needs.describe() + (" (fail-safe)" if fail_safe else "")
        _judge_step(guard, model, (i, inputs, result, expect), (nominal_so_far, fail_safe), fail)
    return found, records


def _judge_step(
    guard: GuardView,
    model: _Model,
    step: tuple[int, StepInput, Any, _Expect],
    flags: tuple[bool, bool],
    fail: Fail,
) -> None:
    """Judge one step's output against what the spec asks (``flags``: every signal nominal so
    far; a faulted signal while the guard has the car)."""
    i, inputs, result, expect = step
    nominal_so_far, fail_safe = flags
    o = tuple(float(x) for x in inputs.command)
    got, warning, handover = read_output(result)
    if got is None:
        fail("restriction", i, f"O' is not three finite numbers: {result!r}")
        return
    if got[0] != o[0] or got[1] > o[1] or got[2] < o[2]:
        fail(
            "restriction",
            i,
            f"O' {show_command(got)} is not a restriction of O {show_command(o)} "
            "(steer kept, throttle <= O's, brake >= O's)",
        )
    if nominal_so_far and got != o:
        fail("transparency", i, f"every signal nominal so far, but O' {show_command(got)} != O")
    if expect.prop == "takeover" and got != o:
        fail("takeover", i, f"{expect.why}, but O' {show_command(got)} != O {show_command(o)}")
    b = guard.brake
    if fail_safe and (got[1] > b.max_throttle or got[2] < b.min_brake):
        fail(
            "fail_safe",
            i,
            f"a faulted signal, but O' {show_command(got)} does not brake ({b.describe()})",
        )
    lacks = _lacks(expect, got, warning, handover) if expect.prop in ("reaction", "dwell") else []
    if lacks:
        e, name = expect.edit, model.names[expect.level - 1]
        fail(
            expect.prop,
            i,
            f"{expect.why}: {name} asks for {e.describe()}, O' {show_command(got)} has "
            + ", ".join(lacks),
        )
    if expect.mode == "disengaged" and handover is False:
        fail("handover", i, f"{expect.why}, the spec requests the hand-over; the guard did not")


def _lacks(
    expect: _Expect, got: tuple[float, float, float], warning: Any, handover: Any
) -> list[str]:
    """What ``got`` lacks of the restriction ``expect`` asks for."""
    e = expect.edit
    checks = (
        (got[1] > e.max_throttle, f"throttle {show_number(got[1])} > {e.max_throttle:g}"),
        (got[2] < e.min_brake, f"brake {show_number(got[2])} < {e.min_brake:g}"),
        (e.warning and warning is False, "no warning"),
        (
            e.handover and handover is False and expect.mode != "disengaged",
            "no hand-over request",
        ),
    )
    return [text for bad, text in checks if bad]
