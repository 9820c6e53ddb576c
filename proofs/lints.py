"""Warnings: design choices that break no property but that a safety reviewer should see.

``deepguard check`` prints them and still exits 0. Each names the spec field it comes from (or
carries a shortest trace when it is a behaviour of the machine):

* ``handover_while_moving`` — the guard requests the hand-over while the vehicle still moves
  (the paper's safe disengagement waits for the stop; the brake is still held, which the
  properties check);
* ``fault_band_below_top_trigger`` — ``timing.fault_band`` is below the band that triggers the
  top level, so a lasting monitor fault never reaches that level (and its hand-over);
* ``no_safe_disengagement`` — L3 lists no ``safe_disengagement``: a stopped car stays braked in
  L3 until a human takes over, the guard never asks for it.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> lint(Machine(compile_spec(load_spec(shipped_spec_path()))))
()
"""

from __future__ import annotations

from typing import NamedTuple

from deepguard.specs import SpecV2

from .machine import Machine, TraceStep, render_trace

_RANK = {"N": 0, "B1": 1, "B2": 2, "B3": 3}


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
    if isinstance(spec, SpecV2):
        if spec.fault_level_number >= len(spec.levels):
            return None
        return CheckWarning(
            "fault_band_below_top_trigger",
            f"fault_level {spec.fault_level} is below the top level {spec.levels[-1].name}: a "
            "lasting fault never reaches the top level (nor its hand-over); fail_safe_fault "
            "still requires every faulted step to brake",
            field="fault_level",
        )
    fault_band = spec.timing.fault_band
    top = max((spec.levels.L1, spec.levels.L2, spec.levels.L3), key=lambda lv: _RANK[lv.trigger])
    if _RANK[fault_band] >= _RANK[top.trigger]:
        return None
    return CheckWarning(
        "fault_band_below_top_trigger",
        f"{fault_band} is below the top trigger {top.trigger}: a lasting monitor fault never "
        "reaches the top level (nor its hand-over); fail_safe_fault still requires every "
        "faulted step to brake",
        field="timing.fault_band",
    )


def _no_disengagement(m: Machine) -> CheckWarning | None:
    if m.facts.disengages:
        return None
    if isinstance(m.spec, SpecV2):
        top = len(m.spec.levels) - 1
        return CheckWarning(
            "no_safe_disengagement",
            f"the top level {m.spec.levels[top].name} lists no safe_disengagement: a stopped car "
            "stays braked until a human takes over; the guard never requests the hand-over",
            field=f"levels.{top}.actions",
        )
    return CheckWarning(
        "no_safe_disengagement",
        "L3 lists no safe_disengagement: a stopped car stays braked in L3 until a human takes "
        "over; the guard never requests the hand-over",
        field="levels.L3.actions",
    )
