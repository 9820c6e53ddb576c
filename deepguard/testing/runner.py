"""Running a guard under test: one trace (:func:`assert_trace`) or hypothesis' sequences
(:func:`check_guard`), and the error that prints the shrunk trace (:mod:`deepguard.testing`).

>>> issubclass(GuardPropertyError, AssertionError)
True
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import hypothesis

from deepguard.enforcer import Automaton, Command  # noqa: F401 - the doctests use Command
from deepguard.errors import GuardPropertyError
from deepguard.specs import GuardSpec, ResolvedBands, Verdict

from .inputs import GuardView, StepInput, Violation, as_automaton, guard_view, input_sequences
from .judge import PROPERTIES, StepRecord, judge_run, read_output, show_command, show_number


# -- running a guard ----------------------------------------------------------------------------
def _describe(guard: GuardView, rec: StepRecord) -> str:
    a = guard.automaton
    sym = a.alphabet[rec.symbol]
    parts = []
    for name, zones, band, fault in zip(a.signals, a.signal_zones, sym.bands, sym.faults):
        value = rec.inputs.verdicts.get(name)
        shown = (
            "fault"
            if isinstance(value, Verdict) and value.fault
            else f"Verdict({zones[value.zone]})"
            if isinstance(value, Verdict)
            else repr(value)
        )
        truth = "fault" if fault else zones[band]
        parts.append(f"{name}={shown}" + ("" if shown in (repr(truth), "fault") else f" [{truth}]"))
    zone = a.describe_speed(sym.speed) or "moving"
    parts.append(f"speed {show_number(rec.inputs.speed)} m/s [{zone}]")
    if sym.human != "none":
        parts.append(sym.human)
    got, warning, handover = read_output(rec.result)
    flags = [f for f, on in (("warning", warning), ("hand-over", handover)) if on]
    out = show_command(got) + (" " + ", ".join(flags) if flags else "")
    e = rec.expect
    names = guard.automaton.level_names
    state = (
        e.mode.upper()
        if e.mode != "auto"
        else names[e.level - 1]
        if e.level
        else f"{names[0]} self-healing"
        if ": heal" in e.why
        else "NOMINAL"
    )
    return (
        f"{', '.join(parts)}: O {show_command(rec.inputs.command)} -> O' {out}"
        f"   [spec: {state}, needs {rec.needs}]"
    )


def _message(guard: GuardView, found: list[Violation], records: list[StepRecord]) -> str:
    first = found[0]
    steps = {v.step for v in found}
    lines = [
        f"{len(found)} violation(s) of the guard's runtime properties "
        f"(spec {guard.spec.name!r}); first at step {first.step}:"
    ]
    lines += [f"  {v.property} @ step {v.step}: {v.message}" for v in found[:5]]
    lines.append(f"trace from a fresh guard ({len(records)} step(s)):")
    lines += [
        f"{'>>' if i in steps else '  '} {i:>2}  {_describe(guard, rec)}"
        for i, rec in enumerate(records)
    ]
    return "\n".join(lines)


def _resetter(guard: Callable[..., Any], reset: Callable[[], Any] | None) -> Callable[[], Any]:
    if reset is not None:
        return reset
    for owner in (guard, getattr(guard, "__self__", None)):
        found = getattr(owner, "reset", None)
        if callable(found):
            return found
    raise TypeError(
        "pass reset=...: every input sequence is judged from a fresh guard "
        "(e.g. reset=enforcer.reset)"
    )


def assert_trace(
    guard: Callable[[StepInput], Any],
    spec: GuardSpec | Automaton | str | Path,
    trace: Sequence[StepInput],
    *,
    reset: Callable[[], Any] | None = None,
    properties: Iterable[str] = PROPERTIES,
    bands: Mapping[str, ResolvedBands] | ResolvedBands | None = None,
) -> None:
    """Reset the guard, run it on ``trace`` and raise :class:`GuardPropertyError` (the trace
    printed step by step) if a property is violated. ``reset`` defaults to the guard's own
    ``reset`` (or that of the object a bound method belongs to).

    >>> from deepguard.enforcer import Enforcer
    >>> enforcer = Enforcer(as_automaton("deepguard"))
    >>> drop_brake = lambda i: enforcer.step(*i).command._replace(brake=i.command.brake)
    >>> b3 = StepInput({"novelty": "B3"}, Command(0.0, 0.9, 0.0), 8.0)
    >>> try:
    ...     assert_trace(drop_brake, "deepguard", [b3], reset=enforcer.reset)
    ... except GuardPropertyError as error:
    ...     print(error.violations[0].message)
    demand L3: L3 asks for throttle<=0, brake>=0.8, warning, O' (0, 0, 0) has brake 0 < 0.8
    """
    g = guard_view(as_automaton(spec), bands)
    _run_and_judge(g, guard, _resetter(guard, reset), trace, properties)


def _run_and_judge(
    g: GuardView,
    guard: Callable[[StepInput], Any],
    reset: Callable[[], Any],
    trace: Sequence[StepInput],
    properties: Iterable[str],
) -> None:
    reset()
    outputs = [guard(inputs) for inputs in trace]
    found, records = judge_run(g, trace, outputs, properties)
    if found:
        raise GuardPropertyError(_message(g, found, records), found, trace)


#: Hypothesis' phases but ``explain`` (slow on sequences; the trace print says what failed).
_PHASES = tuple(p for p in hypothesis.Phase if p is not hypothesis.Phase.explain)


def check_guard(
    guard: Callable[[StepInput], Any],
    spec: GuardSpec | Automaton | str | Path,
    *,
    reset: Callable[[], Any] | None = None,
    properties: Iterable[str] = PROPERTIES,
    bands: Mapping[str, ResolvedBands] | ResolvedBands | None = None,
    settings: hypothesis.settings | None = None,
    **options: Any,
) -> None:
    """Assert ``properties`` of ``guard`` on input sequences drawn by hypothesis
    (:func:`input_sequences`; ``options`` go to it: ``forms``, ``faults``, ``humans``,
    ``max_steps``, ``hold``). Each sequence runs from a fresh guard (``reset``, see
    :func:`assert_trace`); a violation raises :class:`GuardPropertyError` with the shrunk trace
    (hypothesis' shrink, then every step the failure does not need left out).
    ``settings`` default to the current hypothesis profile without a deadline; the
    ``explain`` phase is always left out (slow on sequences; the trace print says what failed).

    >>> from deepguard.enforcer import Enforcer
    >>> enforcer = Enforcer(as_automaton("deepguard"))
    >>> check_guard(lambda i: enforcer.step(*i), "deepguard", reset=enforcer.reset,
    ...             properties=["restriction", "fail_safe"],
    ...             settings=hypothesis.settings(max_examples=10, deadline=None))
    """
    g = guard_view(as_automaton(spec), bands)
    reset = _resetter(guard, reset)
    wanted = tuple(properties)
    judge_run(g, [], [], wanted)  # unknown names fail before hypothesis starts
    sequences = input_sequences(g.automaton, bands=bands, **options)

    def run(trace: list[StepInput]) -> None:
        _run_and_judge(g, guard, reset, trace, wanted)

    if settings is None:
        settings = hypothesis.settings(deadline=None, report_multiple_bugs=False, print_blob=False)
    settings = hypothesis.settings(settings, phases=[p for p in settings.phases if p in _PHASES])
    try:
        hypothesis.given(sequences)(settings(run))()
    except GuardPropertyError as error:
        raise _shortest(g, guard, reset, list(error.trace), wanted, error) from None


def _shortest(
    g: GuardView,
    guard: Callable[[StepInput], Any],
    reset: Callable[[], Any],
    trace: list[StepInput],
    properties: tuple[str, ...],
    error: GuardPropertyError,
) -> GuardPropertyError:
    """Hypothesis' shrunk trace with every step left out that the failure does not need (its
    shrinker can stop at a calm prefix)."""
    failed = {v.property for v in error.violations}
    i = 0
    while i < len(trace) and len(trace) > 1:
        candidate = trace[:i] + trace[i + 1 :]
        try:
            _run_and_judge(g, guard, reset, candidate, properties)
        except GuardPropertyError as shorter:
            if failed & {v.property for v in shorter.violations}:
                trace, error = candidate, shorter
                continue
        except Exception:  # noqa: BLE001 - the guard raised on a trace it never saw: keep the step
            pass
        i += 1
    return error
