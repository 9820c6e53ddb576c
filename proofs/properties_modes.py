"""Decisions of catalogue sections 5-7: recovery, how the driving modes are entered and left,
reachability, deadlock freedom and the outcome-level safety check.

Every decision runs in time linear in states × symbols (bounded recovery included: a longest
path over the nominal transitions instead of ``recover_after`` sweeps of the whole machine), so
the largest timings the schema allows stay quick to prove.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> from .catalogue import CATALOGUE
>>> m = Machine(compile_spec(load_spec(shipped_spec_path())))
>>> outcome_safety(m, next(p for p in CATALOGUE if p.id == "outcome_safety")).holds
True
"""

from __future__ import annotations

import math
from collections import deque

from deepguard.enforcer import Edit

from .catalogue import Property
from .machine import Machine, PropertyResult
from .properties import StepCheck, scan_steps, unmanual


def recovery_depth(m: Machine, symbols: list[int]) -> dict[str, float]:
    """For every state, the most ``symbols`` steps that can pass before NOMINAL is entered
    (0 for NOMINAL itself; ``inf`` when some run of them never enters it, or a state lacks a
    transition on one of them)."""
    depth: dict[str, float] = {m.initial: 0}
    pending: dict[str, int] = {}
    best: dict[str, float] = {}
    preds: dict[str, list[str]] = {s: [] for s in m.succ}
    ready: deque[str] = deque()
    for state, row in m.succ.items():
        if state == m.initial or any(not row[sym] for sym in symbols):
            continue
        targets = [dst for sym in symbols for dst, _ in row[sym] if dst != m.initial]
        for dst in targets:
            preds[dst].append(state)
        pending[state], best[state] = len(targets), 0
        if not targets:
            ready.append(state)
    while ready:
        state = ready.popleft()
        depth[state] = 1 + best[state]
        for src in preds[state]:
            best[src] = max(best[src], depth[state])
            pending[src] -= 1
            if pending[src] == 0:
                ready.append(src)
    return {s: depth.get(s, math.inf) for s in m.succ}


def bounded_recovery(m: Machine, prop: Property) -> PropertyResult:
    """From every L1/L2 state (self-healing aside), every run of ``recover_after`` nominal
    symbols enters NOMINAL."""
    bounds = m.facts.recover
    nominal = m.nominal_symbols()
    depth = recovery_depth(m, nominal)
    cases = 0
    for state in m.order:
        if m.mode[state] != "auto" or m.level[state] not in bounds or m.healing(state):
            continue  # a self-healing state edits nothing: bounded_healing judges its exit
        cases += 1
        bound = bounds[m.level[state]]
        if depth[state] <= bound:
            continue
        # witness: keep choosing a successor that cannot be relied on to recover in time
        more: list[tuple[int, str, Edit]] = []
        current = state
        for k in range(bound, 0, -1):
            choice = next(
                (
                    (sym, dst, edit)
                    for sym in nominal
                    for dst, edit in m.succ[current][sym]
                    if depth[dst] > k - 1
                ),
                None,
            )
            if choice is None:
                break
            more.append(choice)
            current = choice[1]
        return PropertyResult(
            prop,
            False,
            cases,
            f"{bound} consecutive nominal symbols from {state} do not reach NOMINAL",
            m.trace(state, *more),
        )
    return PropertyResult(prop, True, cases)


def _calm_distance(m: Machine, calm: list[int], level: int) -> dict[str, float]:
    """Fewest calm steps from each state to a state below ``level`` (``inf``: never)."""
    before: dict[str, list[str]] = {s: [] for s in m.succ}
    for src, row in m.succ.items():
        for sym in calm:
            for dst, _ in row[sym]:
                before[dst].append(src)
    distance: dict[str, float] = {s: 0 for s in m.succ if m.level[s] < level}
    queue = deque(distance)
    while queue:
        state = queue.popleft()
        for src in before[state]:
            if src not in distance:
                distance[src] = distance[state] + 1
                queue.append(src)
    return {s: distance.get(s, math.inf) for s in m.succ}


def recovery_dwell(m: Machine, prop: Property) -> PropertyResult:
    """After L1/L2 acts, fewer than ``recover_after`` calm steps never lower the level."""
    bounds = m.facts.recover
    alphabet = m.alphabet
    calm = m.symbols(
        lambda i: not m.fx[i].anomalous and not m.fx[i].fault and alphabet[i].human != "takeover"
    )
    anomalous = m.symbols(lambda i: m.fx[i].anomalous and alphabet[i].human != "takeover")
    distance = {n: _calm_distance(m, calm, n) for n in bounds}
    cases = 0
    for state in m.order:
        if m.mode[state] == "manual":
            continue
        healing_source = m.level[state] == 0 or m.healing(state)
        for sym in anomalous:
            for dst, edit in m.succ[state][sym]:
                n = m.level[dst]
                if m.mode[dst] != "auto" or n not in bounds:
                    continue
                bound = bounds[n]
                if m.healing(dst) and healing_source:
                    continue  # a transient tolerated from NOMINAL: no guard action yet
                cases += 1
                if distance[n][dst] >= bound:
                    continue
                more: list[tuple[int, str, Edit]] = [(sym, dst, edit)]
                current = dst
                while m.level[current] >= n:  # walk the calm steps down to the lower level
                    more.append(
                        next(
                            (c, nxt, e)
                            for c in calm
                            for nxt, e in m.succ[current][c]
                            if distance[n][nxt] == distance[n][current] - 1
                        )
                    )
                    current = more[-1][1]
                return PropertyResult(
                    prop,
                    False,
                    cases,
                    f"{m.symbol(sym)} in {state} makes {dst} act (level {n}), but "
                    f"{distance[n][dst]:g} calm step(s) lower the level again (recover_after "
                    f"is {bound})",
                    m.trace(state, *more),
                )
    return PropertyResult(prop, True, cases)


def handover_exit(m: Machine, prop: Property) -> PropertyResult:
    """DISENGAGED is left only by a human event; the top level only towards DISENGAGED or
    MANUAL (a re-engage does not cancel the latch)."""
    top = m.facts.top_state

    def bad(state: str, sym: int, dst: str, edit: Edit) -> bool:
        if state == "DISENGAGED":
            return m.alphabet[sym].human == "none" and dst != state
        return dst not in (top, "DISENGAGED") and m.mode[dst] != "manual"

    def why(state: str, sym: int, dst: str, edit: Edit) -> str:
        if state == "DISENGAGED":
            return f"{state} is left to {dst} on {m.symbol(sym)} without a human event"
        return f"{state} is left to {dst} on {m.symbol(sym)}: neither DISENGAGED nor MANUAL"

    return scan_steps(
        m,
        prop,
        [s for s in m.order if s in (top, "DISENGAGED")],
        m.plain_first,
        StepCheck(bad=bad, why=why),
    )


def manual_only_by_takeover(m: Machine, prop: Property) -> PropertyResult:
    """No symbol but a takeover leads from an automatic or disengaged state into MANUAL."""
    others = m.symbols(lambda i: m.alphabet[i].human != "takeover")
    return scan_steps(
        m,
        prop,
        unmanual(m),
        others,
        StepCheck(
            bad=lambda state, sym, dst, edit: m.mode[dst] == "manual",
            why=lambda state, sym, dst, edit: (
                f"{state} enters {dst} (commands pass through unedited) on "
                f"{m.symbol(sym)} without a takeover event"
            ),
        ),
    )


def takeover_honoured(m: Machine, prop: Property) -> PropertyResult:
    """Every takeover symbol, in every reachable state, leads into MANUAL."""
    takeovers = m.symbols(lambda i: m.alphabet[i].human == "takeover")
    return scan_steps(
        m,
        prop,
        m.order,
        takeovers,
        StepCheck(
            bad=lambda state, sym, dst, edit: m.mode[dst] != "manual",
            why=lambda state, sym, dst, edit: (
                f"a takeover ({m.symbol(sym)}) in {state} leads to {dst}, not MANUAL"
            ),
        ),
    )


def safe_disengagement(m: Machine, prop: Property) -> PropertyResult:
    """When the top level lists ``safe_disengagement``, a stopped top-level state hands over,
    braked."""
    if not m.facts.disengages:
        return PropertyResult(prop, True, 0)
    brake = m.facts.brake
    floor = brake.min_brake
    top = m.facts.top
    stopped = m.symbols(lambda i: m.alphabet[i].stopped and m.alphabet[i].human == "none")
    return scan_steps(
        m,
        prop,
        [s for s in m.order if m.level[s] == top and m.mode[s] != "manual"],
        stopped,
        StepCheck(
            bad=lambda state, sym, dst, edit: not edit.handover or not edit.covers(brake),
            why=lambda state, sym, dst, edit: (
                f"the car is stopped in {state} ({m.symbol(sym)}) but the step outputs "
                f"'{edit.describe()}' instead of the hand-over request with throttle 0 "
                f"and brake >= {floor:g}"
            ),
        ),
    )


def reachability(m: Machine, prop: Property) -> PropertyResult:
    """Every declared level and every state is reachable from NOMINAL on fault-free inputs."""
    _, order = m.tree(m.symbols(lambda i: not m.fx[i].fault))
    reached = set(order)
    reached_levels = {m.level[s] for s in order if m.mode[s] == "auto"}
    names = m.facts.level_names
    missing = [names[n - 1] for n in range(1, len(names) + 1) if n not in reached_levels]
    if missing:
        return PropertyResult(
            prop,
            False,
            len(names),
            f"level(s) {', '.join(missing)} unreachable from NOMINAL without a monitor fault",
        )
    dead = [s for s in m.succ if s not in reached]
    if dead:
        more = f" and {len(dead) - 10} more" if len(dead) > 10 else ""
        faulty = [s for s in dead if s in m.position]
        how = " (reached only through a monitor fault)" if faulty == dead else ""
        return PropertyResult(
            prop,
            False,
            len(m.succ),
            f"state(s) {', '.join(dead[:10])}{more} unreachable from NOMINAL on fault-free "
            f"inputs{how}",
        )
    return PropertyResult(prop, True, len(names) + len(m.succ))


def no_deadlock(m: Machine, prop: Property) -> PropertyResult:
    """NOMINAL can be reached again from every reachable state."""
    pred: dict[str, set[str]] = {s: set() for s in m.succ}
    for src, row in m.succ.items():
        for targets in row:
            for dst, _ in targets:
                pred[dst].add(src)
    back = {m.initial}
    queue = deque([m.initial])
    while queue:
        for src in pred[queue.popleft()]:
            if src not in back:
                back.add(src)
                queue.append(src)
    for state in m.order:
        if state not in back:
            return PropertyResult(
                prop,
                False,
                len(m.order),
                f"NOMINAL cannot be reached from {state}",
                m.trace(state),
            )
    return PropertyResult(prop, True, len(m.order))


def outcome_safety(m: Machine, prop: Property) -> PropertyResult:
    """Without a takeover, no B3 or faulted step while moving lets throttle through or
    withholds the emergency brake, in any state (no mode or level is excluded)."""
    brake = m.facts.brake
    floor = brake.min_brake
    alphabet = m.alphabet
    no_takeover = m.symbols(lambda i: alphabet[i].human != "takeover")
    danger = [i for i in no_takeover if not alphabet[i].stopped and m.fx[i].danger]
    parent, order = m.tree(no_takeover)
    return scan_steps(
        m,
        prop,
        order,
        danger,
        StepCheck(
            bad=lambda state, sym, dst, edit: not edit.covers(brake),
            why=lambda state, sym, dst, edit: (
                f"{m.symbol(sym)} while moving, in {state} (reached without a takeover), "
                f"outputs '{edit.describe()}': throttle is not cut to 0 with brake >= "
                f"{floor:g}"
            ),
        ),
        parent=parent,
    )
