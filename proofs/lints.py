"""Warnings: design choices that break no property but that a safety reviewer should see.

``deepguard check`` prints them and still exits 0. Each names the spec field it comes from (or
carries a shortest trace when it is a behaviour of the machine):

* ``handover_while_moving`` — the guard requests the hand-over while the vehicle still moves
  (the paper's safe disengagement waits for the stop; the brake is still held, which the
  properties check);
* ``fault_band_below_top_trigger`` — a lasting fault of every signal demands less than the
  top level (v1: ``timing.fault_band`` below the top trigger; v2: ``fault_level`` or the
  signals' ``fault_band``), so it never reaches that level (and its hand-over);
* ``no_safe_disengagement`` — the top level lists no ``safe_disengagement``: a stopped car
  stays braked until a human takes over, the guard never asks for it.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> lint(Machine(compile_spec(load_spec(shipped_spec_path()))))
()
"""

from __future__ import annotations

from typing import NamedTuple

from deepguard.specs import source_field

from .machine import Machine, TraceStep, render_trace


class CheckWarning(NamedTuple):
    """One warning of :func:`lint`."""

    id: str
    message: str
    field: str = ""
    trace: tuple[TraceStep, ...] = ()

    def render(self) -> str:
        """One line (plus the trace, if any), as ``deepguard check`` prints it."""
        where = f"{self.field}: " if self.field else ""
        lines = [f"warning   {self.id:<30} {where}{self.message}"]
        if self.trace:
            lines.append("          trace: " + render_trace(self.trace))
        return "\n".join(lines)


def lint(m: Machine) -> tuple[CheckWarning, ...]:
    """The warnings for the machine ``m`` and its spec (empty for the shipped specs)."""
    found = [_handover_while_moving(m), _fault_band_below_top_trigger(m), _no_disengagement(m)]
    return tuple(w for w in found if w is not None)


def _handover_while_moving(m: Machine) -> CheckWarning | None:
    moving = m.symbols(lambda i: not m.alphabet[i].stopped)
    for state in m.order:
        if m.mode[state] == "disengaged":
            continue  # the request is already up; it stays up while the human is awaited
        for sym in moving:
            for dst, edit in m.succ[state][sym]:
                if edit.handover:
                    return CheckWarning(
                        "handover_while_moving",
                        f"{state} requests the hand-over on {m.symbol(sym)} while the vehicle "
                        f"moves (into {dst}); safe disengagement normally waits for the stop",
                        trace=m.trace(state, (sym, dst, edit)),
                    )
    return None


def _fault_band_below_top_trigger(m: Machine) -> CheckWarning | None:
    spec = m.spec
    top = len(spec.levels)
    lasting = [
        f.demand
        for f, sym in zip(m.fx, m.alphabet)
        if all(sym.faults) and not sym.stopped and sym.human == "none"
    ]
    if max(lasting) >= top:
        return None
    field = (
        "fault_level" if spec.fault_level_number else f"signals.{spec.signal_names[0]}.fault_band"
    )
    return CheckWarning(
        "fault_band_below_top_trigger",
        f"a lasting fault of every signal ({m.facts.fault_rule}) demands at most "
        f"{spec.levels[max(lasting) - 1].name if max(lasting) else 'no level'}, below the top "
        f"level {spec.levels[-1].name}: it never reaches the top level (nor its hand-over); "
        "fail_safe_fault still requires every faulted step to brake",
        field=source_field(spec, field),
    )


def _no_disengagement(m: Machine) -> CheckWarning | None:
    if m.facts.disengages:
        return None
    top = len(m.spec.levels) - 1
    return CheckWarning(
        "no_safe_disengagement",
        f"the top level {m.spec.levels[top].name} lists no safe_disengagement: a stopped car "
        "stays braked until a human takes over; the guard never requests the hand-over",
        field=source_field(m.spec, f"levels.{top}.actions"),
    )
