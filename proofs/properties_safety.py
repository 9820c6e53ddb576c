"""Decisions of the step properties issue 19 added over the machine: decisive signals stop the
car on their own, a hand-over request while moving brakes, and MANUAL is left only by a
re-engage into at least the demanded level.

Each scans the reachable states × the symbols it speaks about, like the properties of
:mod:`~deepguard.proofs.properties`, so a violation comes with a shortest trace.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> from .catalogue import CATALOGUE
>>> m = Machine(compile_spec(load_spec(shipped_spec_path("deepguard-aware"))))
>>> decisive_signals(m, next(p for p in CATALOGUE if p.id == "decisive_signals")).holds
True
"""

from __future__ import annotations

from deepguard.enforcer import Edit

from .catalogue import Property
from .machine import Machine, PropertyResult
from .properties import StepCheck, scan_steps, unmanual


def decisive_signals(m: Machine, prop: Property) -> PropertyResult:
    """A decisive signal at its top band alone brakes into a level protecting what it decides,
    in every automatic or disengaged state and speed zone."""
    brake, fx = m.facts.brake, m.facts.symbols
    decides, protects = m.facts.decides, m.facts.protects
    decided = {req for reqs in decides.values() for req in reqs}
    undecided = [req for req in m.spec.requirements if req not in decided]
    if undecided:
        return PropertyResult(
            prop,
            False,
            len(m.spec.requirements),
            f"no decisive signal decides {', '.join(undecided)}: every signal that could is "
            "advisory or `decides` other requirements, so no evidence alone ever stops the car "
            "for it",
        )
    alone = m.symbols(lambda i: bool(fx[i].decisive))

    def bad(state: str, sym: int, dst: str, edit: Edit) -> bool:
        missing = set(decides[fx[sym].decisive]) - protects[m.level[dst]]
        return not edit.covers(brake) or bool(missing)

    def why(state: str, sym: int, dst: str, edit: Edit) -> str:
        signal = fx[sym].decisive
        missing = sorted(set(decides[signal]) - protects[m.level[dst]])
        if not edit.covers(brake):
            return (
                f"the decisive signal {signal!r} at its top band alone ({m.symbol(sym)}) in "
                f"{state} outputs '{edit.describe()}' instead of throttle 0 and brake >= "
                f"{brake.min_brake:g} (declare it `role: advisory` if it must never stop the "
                "car by itself)"
            )
        return (
            f"the decisive signal {signal!r} at its top band alone ({m.symbol(sym)}) leads to "
            f"{dst}, whose level does not protect {', '.join(missing)} that the signal decides"
        )

    return scan_steps(m, prop, unmanual(m), alone, StepCheck(bad=bad, why=why))


def handover_brakes(m: Machine, prop: Property) -> PropertyResult:
    """No moving step requests the hand-over without a brake step."""
    brake = m.facts.brake
    moving = m.symbols(lambda i: not m.alphabet[i].stopped)
    return scan_steps(
        m,
        prop,
        m.order,
        moving,
        StepCheck(
            bad=lambda state, sym, dst, edit: edit.handover and not edit.covers(brake),
            why=lambda state, sym, dst, edit: (
                f"{m.symbol(sym)} in {state} requests the hand-over while the vehicle moves "
                f"with '{edit.describe()}': no throttle 0 and brake >= {brake.min_brake:g}"
            ),
        ),
    )


def reengage_safe(m: Machine, prop: Property) -> PropertyResult:
    """MANUAL is left only by a re-engage, into a state of at least the demanded level."""
    fx = m.fx

    def bad(state: str, sym: int, dst: str, edit: Edit) -> bool:
        if m.mode[dst] == "manual":
            return False
        return m.alphabet[sym].human != "reengage" or m.level[dst] < fx[sym].demand

    def why(state: str, sym: int, dst: str, edit: Edit) -> str:
        if m.alphabet[sym].human != "reengage":
            return f"{state} is left to {dst} on {m.symbol(sym)} without a re-engage event"
        asked = m.facts.level_names[fx[sym].demand - 1]
        return (
            f"a re-engage ({m.symbol(sym)}) hands the car back to the ADS in {dst} (level "
            f"{m.level[dst]}) with '{edit.describe()}' although its input triggers {asked}"
        )

    manual = [s for s in m.order if m.mode[s] == "manual"]
    return scan_steps(m, prop, manual, m.plain_first, StepCheck(bad=bad, why=why))
