"""Decisions of catalogue sections 1-4: transparency, monotone escalation, same-step reaction
(for bands and for monitor faults), determinism and totality.

Each decision enumerates the reachable states (in breadth-first order, so the first violation
found has a shortest trace) × the symbols the property speaks about.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> from .catalogue import CATALOGUE
>>> m = Machine(compile_spec(load_spec(shipped_spec_path())))
>>> prop = next(p for p in CATALOGUE if p.id == "fail_safe_fault")
>>> fail_safe_fault(m, prop).holds
True
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

from deepguard.enforcer import IDENTITY, Edit

from .catalogue import Property
from .machine import Machine, PropertyResult, Tree

Step = Callable[[str, int, str, Edit], bool]
Message = Callable[[str, int, str, Edit], str]


@dataclass(frozen=True)
class StepCheck:
    """What :func:`scan_steps` asks of each transition (state, sym, dst, edit): it violates
    the property when ``bad``, said by the message ``why``; ``skip``: not a case at all (the
    doctest of :func:`scan_steps` builds one)."""

    bad: Step
    why: Message
    skip: Step | None = None


def scan_steps(
    m: Machine,
    prop: Property,
    states: Iterable[str],
    symbols: Iterable[int],
    check: StepCheck,
    *,
    parent: Tree | None = None,
) -> PropertyResult:
    """Check every transition (state, sym, dst, edit) of ``states`` × ``symbols``, in order:
    those ``check.skip`` accepts are not cases; the first that is ``check.bad`` fails with
    message ``check.why`` and the trace to its state followed by that step (shortest in
    ``parent``'s tree, by default the machine's).

    >>> from deepguard.enforcer import compile_spec
    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> from .catalogue import CATALOGUE
    >>> m = Machine(compile_spec(load_spec(shipped_spec_path())))
    >>> prop = next(p for p in CATALOGUE if p.id == "transparency")
    >>> moves = StepCheck(bad=lambda state, sym, dst, edit: dst != m.initial,
    ...                   why=lambda state, sym, dst, edit: f"{state} moves to {dst}")
    >>> result = scan_steps(m, prop, [m.initial], m.nominal_symbols(), moves)
    >>> result.holds, result.cases > 0
    (True, True)
    """
    symbols = list(symbols)
    cases = 0
    for state in states:
        row = m.succ[state]
        for sym in symbols:
            for dst, edit in row[sym]:
                if check.skip is not None and check.skip(state, sym, dst, edit):
                    continue
                cases += 1
                if check.bad(state, sym, dst, edit):
                    return PropertyResult(
                        prop,
                        False,
                        cases,
                        check.why(state, sym, dst, edit),
                        m.trace(state, (sym, dst, edit), parent=parent),
                    )
    return PropertyResult(prop, True, cases)


def transparency(m: Machine, prop: Property) -> PropertyResult:
    """From NOMINAL every nominal symbol keeps NOMINAL with the identity edit."""
    return scan_steps(
        m,
        prop,
        [m.initial],
        m.nominal_symbols(),
        StepCheck(
            bad=lambda state, sym, dst, edit: dst != m.initial or edit != IDENTITY,
            why=lambda state, sym, dst, edit: (
                f"nominal symbol {m.symbol(sym)} moves NOMINAL to {dst} with edit "
                f"'{edit.describe()}'"
            ),
        ),
    )


def escalation_order(m: Machine, prop: Property) -> PropertyResult:
    """In every state, a higher band (all else equal) never leads to a lower level. From a
    MANUAL state a higher band that keeps the human driving is no case (the guard does not
    drive there: which band may hand the car back is judged by ``reengage_safe`` and the
    resume properties)."""
    cases = 0
    for state in m.order:
        row = m.succ[state]
        manual = m.mode[state] == "manual"
        for low, high in m.band_pairs:
            for dst_low, _ in row[low]:
                for dst_high, edit_high in row[high]:
                    if manual and m.mode[dst_high] == "manual":
                        continue  # the human keeps driving: no guard level is lowered
                    cases += 1
                    if m.level[dst_high] < m.level[dst_low]:
                        return PropertyResult(
                            prop,
                            False,
                            cases,
                            f"in {state}, {m.symbol(high)} leads to {dst_high} (level "
                            f"{m.level[dst_high]}) but the lower {m.symbol(low)} leads to "
                            f"{dst_low} (level {m.level[dst_low]})",
                            m.trace(state, (high, dst_high, edit_high)),
                        )
    return PropertyResult(prop, True, cases)


def no_deescalation(m: Machine, prop: Property) -> PropertyResult:
    """Under an anomalous band (no takeover) no automatic state lowers its level."""
    anomalous = m.symbols(lambda i: m.fx[i].anomalous and m.alphabet[i].human != "takeover")
    return scan_steps(
        m,
        prop,
        unmanual(m),
        anomalous,
        StepCheck(
            bad=lambda state, sym, dst, edit: m.level[dst] < m.level[state],
            why=lambda state, sym, dst, edit: (
                f"under anomalous {m.symbol(sym)}, {state} (level "
                f"{m.level[state]}) de-escalates to {dst} (level {m.level[dst]})"
            ),
        ),
    )


def nested_actions(m: Machine, prop: Property) -> PropertyResult:
    """actions(L1) ⊆ actions(L2) ⊆ ... ⊆ actions(top) in the spec."""
    names, actions = m.facts.level_names, m.facts.level_actions
    for k in range(len(names) - 1):
        missing = [a for a in actions[k] if a not in actions[k + 1]]
        if missing:
            return PropertyResult(
                prop,
                False,
                k + 1,
                f"{names[k + 1]} lacks {names[k]}'s action(s) {', '.join(missing)}",
            )
    return PropertyResult(prop, True, max(len(names) - 1, 0))


def restrictiveness(m: Machine, prop: Property) -> PropertyResult:
    """Every edit output into a higher level covers every edit output into a lower one."""
    # every reachable transition into an automatic/disengaged state, grouped by target level
    # (v2: per speed zone, since a speed limit's edit depends on it)
    contexts: dict[int, dict[int, list[tuple[str, int, str, Edit]]]] = {}
    for state in m.order:
        for sym, targets in enumerate(m.succ[state]):
            for dst, edit in targets:
                if m.mode[dst] != "manual":
                    by_level = contexts.setdefault(m.fx[sym].context, {})
                    by_level.setdefault(m.level[dst], []).append((state, sym, dst, edit))
    cases = 0
    for by_level in contexts.values():
        result = _restrictive_levels(m, prop, by_level)
        cases += result.cases
        if not result.holds:
            return result
    return PropertyResult(prop, True, cases)


def _restrictive_levels(
    m: Machine, prop: Property, by_level: dict[int, list[tuple[str, int, str, Edit]]]
) -> PropertyResult:
    cases = 0
    levels = sorted(by_level)
    for i, low in enumerate(levels):
        low_edits: dict[Edit, tuple[str, int, str, Edit]] = {}
        for item in by_level[low]:
            low_edits.setdefault(item[3], item)
        for high in levels[i + 1 :]:
            seen: set[Edit] = set()
            for state, sym, dst, edit in by_level[high]:
                if edit in seen:
                    continue
                seen.add(edit)
                for weaker, example in low_edits.items():
                    cases += 1
                    if not edit.covers(weaker):
                        return PropertyResult(
                            prop,
                            False,
                            cases,
                            f"level {high} outputs '{edit.describe()}' (into {dst}) which is "
                            f"less restrictive than level {low}'s '{weaker.describe()}' "
                            f"(into {example[2]})",
                            m.trace(state, (sym, dst, edit)),
                        )
    return PropertyResult(prop, True, cases)


def declared_edit(m: Machine, number: int, sym: int = 0) -> Edit:
    """The least edit level ``number``'s actions ask for on symbol ``sym`` (warning, throttle
    cap, brake floor; v2: a speed limit in the symbol's speed zone)."""
    return m.facts.declared(number, sym)


def actions_applied(m: Machine, prop: Property) -> PropertyResult:
    """Transitions into a level-n state output at least level n's declared edit."""

    def skip(state: str, sym: int, dst: str, edit: Edit) -> bool:
        n = m.level[dst]
        return n == 0 or m.mode[dst] == "manual" or m.healing(dst)

    def why(state: str, sym: int, dst: str, edit: Edit) -> str:
        n = m.level[dst]
        return (
            f"{m.symbol(sym)} in {state} enters {dst} (level {n}) with "
            f"'{edit.describe()}', short of {m.facts.level_names[n - 1]}'s actions "
            f"'{declared_edit(m, n, sym).describe()}'"
        )

    return scan_steps(
        m,
        prop,
        m.order,
        m.plain_first,
        StepCheck(
            bad=lambda state, sym, dst, edit: not edit.covers(declared_edit(m, m.level[dst], sym)),
            why=why,
            skip=skip,
        ),
    )


def unmanual(m: Machine) -> list[str]:
    """The reachable automatic and disengaged states, in breadth-first order."""
    return [s for s in m.order if m.mode[s] != "manual"]


def level_response(m: Machine, prop: Property) -> PropertyResult:
    """No symbol (but a takeover) lands below the level the triggers assign to its band."""
    others = m.symbols(lambda i: m.alphabet[i].human != "takeover")
    return scan_steps(
        m,
        prop,
        unmanual(m),
        others,
        StepCheck(
            bad=lambda state, sym, dst, edit: m.level[dst] < m.fx[sym].demand,
            why=lambda state, sym, dst, edit: (
                f"{m.symbol(sym)} in {state} leads to {dst} (level {m.level[dst]}) although its "
                f"input triggers {m.facts.level_names[m.fx[sym].demand - 1]}"
            ),
        ),
    )


def same_step_reaction(m: Machine, prop: Property) -> PropertyResult:
    """B3 (or a fault mapped to it) brakes in that step, in automatic/disengaged states."""
    brake = m.facts.brake
    floor = brake.min_brake
    reacting = m.symbols(lambda i: m.fx[i].top and m.alphabet[i].human != "takeover")
    return scan_steps(
        m,
        prop,
        unmanual(m),
        reacting,
        StepCheck(
            bad=lambda state, sym, dst, edit: not edit.covers(brake),
            why=lambda state, sym, dst, edit: (
                f"{m.symbol(sym)} in {state} outputs '{edit.describe()}' "
                f"instead of throttle 0 and brake >= {floor:g}"
            ),
        ),
    )


def fail_safe_fault(m: Machine, prop: Property) -> PropertyResult:
    """A faulted step brakes (throttle 0, brake >= the emergency floor) wherever it leads,
    except into MANUAL; unlike ``same_step_reaction`` it ignores ``timing.fault_band``."""
    brake = m.facts.brake
    floor = brake.min_brake
    faulted = m.symbols(lambda i: m.fx[i].fault)
    return scan_steps(
        m,
        prop,
        m.order,
        faulted,
        StepCheck(
            bad=lambda state, sym, dst, edit: not edit.covers(brake),
            why=lambda state, sym, dst, edit: (
                f"a monitor fault ({m.symbol(sym)}) in {state} outputs "
                f"'{edit.describe()}' instead of throttle 0 and brake >= {floor:g} "
                f"({m.facts.fault_rule})"
            ),
            skip=lambda state, sym, dst, edit: m.mode[dst] == "manual",
        ),
    )


def determinism(m: Machine, prop: Property) -> PropertyResult:
    """Exactly one transition for every state and symbol, no stray edges."""
    cases = 0
    if m.stray:
        src, key, dst = m.stray[0]
        return PropertyResult(
            prop, False, cases, f"edge {src} -> {dst} has no valid symbol or target ({key!r})"
        )
    for state in sorted(m.succ, key=lambda s: (s not in m.position, m.position.get(s, 0))):
        for sym, targets in enumerate(m.succ[state]):
            cases += 1
            if len(targets) != 1:
                what = "no transition" if not targets else f"{len(targets)} transitions"
                trace = m.trace(state) if state in m.parent else ()
                return PropertyResult(
                    prop, False, cases, f"{state} has {what} on {m.symbol(sym)}", trace
                )
    return PropertyResult(prop, True, cases)
