"""Exhaustive checker of the property catalogue (DESIGN §3.3) over a compiled automaton.

Every property is decided by enumerating the reachable states × the whole input alphabet of
the networkx graph, so a "proved" is a proof for the finite machine — and, since the score is
abstracted to its band by a monotone map, for every real-valued score trace. A violated
property comes with a shortest counterexample: the input trace from NOMINAL to the offending
transition.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> report = check(compile_spec(load_spec(shipped_spec_path())))
>>> report.holds, len(report.results)
(True, 11)
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

from deepguard.enforcer import IDENTITY, Automaton, Edit

if TYPE_CHECKING:
    import networkx as nx


class Property(NamedTuple):
    """One entry of the catalogue."""

    id: str
    catalogue: str
    statement: str


CATALOGUE: tuple[Property, ...] = (
    Property(
        "transparency",
        "1",
        "from NOMINAL, a nominal symbol (band N, no fault, no human event) keeps NOMINAL and "
        "outputs the identity edit: under nominal verdicts O' = O",
    ),
    Property(
        "escalation_order",
        "2a",
        "in every state, a higher band never leads to a lower level than a lower band would",
    ),
    Property(
        "no_deescalation_under_anomaly",
        "2b",
        "while the band is above N (and no human takes over) the level never decreases",
    ),
    Property(
        "nested_actions",
        "2c",
        "guard actions are nested: actions(L1) ⊆ actions(L2) ⊆ actions(L3)",
    ),
    Property(
        "restrictiveness",
        "2c",
        "edits get no less restrictive with the level: every edit output at a higher level "
        "caps throttle, floors brake and flags at least as much as every edit at a lower level",
    ),
    Property(
        "same_step_reaction",
        "3",
        "band B3 (or a fault mapped to it) yields, in that very step, throttle 0 and brake at "
        "least the emergency floor (in every automatic or disengaged state, no takeover)",
    ),
    Property(
        "determinism_totality",
        "4",
        "every state has exactly one transition for every input symbol",
    ),
    Property(
        "bounded_recovery",
        "5",
        "from every L1/L2 state, recover_after consecutive nominal symbols reach NOMINAL",
    ),
    Property(
        "handover_exit",
        "5",
        "DISENGAGED is left only by a human event; L3 is left only towards DISENGAGED or by a "
        "human event (no self-healing back into driving)",
    ),
    Property(
        "reachability",
        "6",
        "every declared level and every state of the machine is reachable from NOMINAL",
    ),
    Property(
        "no_deadlock",
        "6",
        "NOMINAL can be reached again from every reachable state",
    ),
)
PROPERTY_IDS: tuple[str, ...] = tuple(p.id for p in CATALOGUE)


class TraceStep(NamedTuple):
    """One transition of a counterexample."""

    source: str
    symbol: str
    target: str
    edit: str


@dataclass(frozen=True)
class PropertyResult:
    """The verdict on one property."""

    property: Property
    holds: bool
    cases: int
    message: str = ""
    trace: tuple[TraceStep, ...] = ()

    @property
    def id(self) -> str:
        """The property id (e.g. ``same_step_reaction``)."""
        return self.property.id

    def render(self) -> str:
        """One line (plus the trace when violated), as ``deepguard check`` prints it."""
        if self.holds:
            return f"proved    {self.id:<30} ({self.cases} cases) {self.property.statement}"
        lines = [f"VIOLATED  {self.id:<30} {self.message}"]
        if self.trace:
            lines.append("          trace: " + render_trace(self.trace))
        return "\n".join(lines)


@dataclass(frozen=True)
class CheckReport:
    """All property results for one automaton."""

    spec_name: str
    spec_sha256: str
    automaton_sha256: str
    states: int
    symbols: int
    reachable: int
    results: tuple[PropertyResult, ...] = field(default_factory=tuple)

    @property
    def holds(self) -> bool:
        """True when every property is proved."""
        return all(r.holds for r in self.results)

    @property
    def violated(self) -> tuple[str, ...]:
        """Ids of the violated properties."""
        return tuple(r.id for r in self.results if not r.holds)

    def result(self, property_id: str) -> PropertyResult:
        """The result for ``property_id``."""
        return next(r for r in self.results if r.id == property_id)


def render_trace(trace: Iterable[TraceStep]) -> str:
    """``NOMINAL --B1--> L1.heal1 --B3--> L3 [throttle<=0, ...]``."""
    steps = list(trace)
    if not steps:
        return ""
    text = steps[0].source
    for step in steps:
        text += f" --{step.symbol}--> {step.target}"
    return text + f" [{steps[-1].edit}]"


class _Machine:
    """The graph read into plain dictionaries for fast exhaustive enumeration."""

    def __init__(self, automaton: Automaton, graph: nx.MultiDiGraph) -> None:
        self.automaton = automaton
        self.spec = automaton.spec
        self.initial = automaton.initial
        self.n_symbols = len(automaton.alphabet)
        self.alphabet = automaton.alphabet
        self.level = {n: d["level"] for n, d in graph.nodes(data=True)}
        self.mode = {n: d["mode"] for n, d in graph.nodes(data=True)}
        self.succ: dict[str, list[list[tuple[str, Edit]]]] = {
            n: [[] for _ in range(self.n_symbols)] for n in graph.nodes
        }
        self.stray: list[tuple[str, int, str]] = []
        for src, dst, key, data in graph.edges(keys=True, data=True):
            if isinstance(key, int) and 0 <= key < self.n_symbols and dst in self.level:
                self.succ[src][key].append((dst, data["edit"]))
            else:
                self.stray.append((src, key, dst))
        self.top_zone = len(automaton.zones) - 1
        alphabet = automaton.alphabet
        # symbol pairs that differ only in the band, lower band first (for escalation order)
        self.band_pairs = [
            (low, high)
            for low in range(self.n_symbols)
            for high in range(low + 1, self.n_symbols)
            if alphabet[low].zone < alphabet[high].zone and alphabet[low][1:] == alphabet[high][1:]
        ]
        self.refresh()

    def refresh(self) -> None:
        """Recompute the shortest-path tree from the initial state (after editing ``succ``)."""
        self.parent: dict[str, tuple[str, int, Edit] | None] = {self.initial: None}
        self.order: list[str] = [self.initial]
        queue = deque([self.initial])
        while queue:
            state = queue.popleft()
            for sym, targets in enumerate(self.succ[state]):
                for dst, edit in targets:
                    if dst not in self.parent:
                        self.parent[dst] = (state, sym, edit)
                        self.order.append(dst)
                        queue.append(dst)

    def symbol(self, sym: int) -> str:
        return self.automaton.describe_symbol(sym)

    def path_to(self, state: str) -> list[TraceStep]:
        steps: list[TraceStep] = []
        while self.parent[state] is not None:
            prev, sym, edit = self.parent[state]  # type: ignore[misc]
            steps.append(TraceStep(prev, self.symbol(sym), state, edit.describe()))
            state = prev
        return steps[::-1]

    def trace(self, state: str, *more: tuple[int, str, Edit]) -> tuple[TraceStep, ...]:
        steps = self.path_to(state)
        src = state
        for sym, dst, edit in more:
            steps.append(TraceStep(src, self.symbol(sym), dst, edit.describe()))
            src = dst
        return tuple(steps)

    def symbols(self, predicate: Callable[[int], bool]) -> list[int]:
        return [i for i in range(self.n_symbols) if predicate(i)]

    def nominal_symbols(self) -> list[int]:
        return self.symbols(
            lambda i: (
                self.alphabet[i].zone == 0
                and not self.alphabet[i].fault
                and self.alphabet[i].human == "none"
            )
        )


def _transparency(m: _Machine, prop: Property) -> PropertyResult:
    cases = 0
    for sym in m.nominal_symbols():
        for dst, edit in m.succ[m.initial][sym]:
            cases += 1
            if dst != m.initial or edit != IDENTITY:
                return PropertyResult(
                    prop,
                    False,
                    cases,
                    f"nominal symbol {m.symbol(sym)} moves NOMINAL to {dst} with edit "
                    f"'{edit.describe()}'",
                    m.trace(m.initial, (sym, dst, edit)),
                )
    return PropertyResult(prop, True, cases)


def _escalation_order(m: _Machine, prop: Property) -> PropertyResult:
    cases = 0
    for state in m.order:
        row = m.succ[state]
        for low, high in m.band_pairs:
            for dst_low, _ in row[low]:
                for dst_high, edit_high in row[high]:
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


def _no_deescalation(m: _Machine, prop: Property) -> PropertyResult:
    cases = 0
    anomalous = m.symbols(
        lambda i: (
            m.automaton.effective_zone(m.alphabet[i]) > 0 and m.alphabet[i].human != "takeover"
        )
    )
    for state in m.order:
        if m.mode[state] == "manual":
            continue
        for sym in anomalous:
            for dst, edit in m.succ[state][sym]:
                cases += 1
                if m.level[dst] < m.level[state]:
                    return PropertyResult(
                        prop,
                        False,
                        cases,
                        f"under anomalous {m.symbol(sym)}, {state} (level {m.level[state]}) "
                        f"de-escalates to {dst} (level {m.level[dst]})",
                        m.trace(state, (sym, dst, edit)),
                    )
    return PropertyResult(prop, True, cases)


def _nested_actions(m: _Machine, prop: Property) -> PropertyResult:
    levels = m.spec.levels
    for lower, upper in (("L1", "L2"), ("L2", "L3")):
        missing = [
            a for a in getattr(levels, lower).actions if a not in getattr(levels, upper).actions
        ]
        if missing:
            return PropertyResult(
                prop, False, 2, f"{upper} lacks {lower}'s action(s) {', '.join(missing)}"
            )
    return PropertyResult(prop, True, 2)


def _restrictiveness(m: _Machine, prop: Property) -> PropertyResult:
    # every reachable transition into an automatic/disengaged state, grouped by target level
    by_level: dict[int, list[tuple[str, int, str, Edit]]] = {}
    for state in m.order:
        for sym, targets in enumerate(m.succ[state]):
            for dst, edit in targets:
                if m.mode[dst] != "manual":
                    by_level.setdefault(m.level[dst], []).append((state, sym, dst, edit))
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


def _same_step_reaction(m: _Machine, prop: Property) -> PropertyResult:
    floor = m.spec.actions.emergency_brake.min_brake
    cases = 0
    reacting = m.symbols(
        lambda i: (
            m.automaton.effective_zone(m.alphabet[i]) == m.top_zone
            and m.alphabet[i].human != "takeover"
        )
    )
    for state in m.order:
        if m.mode[state] == "manual":
            continue
        for sym in reacting:
            for dst, edit in m.succ[state][sym]:
                cases += 1
                if edit.max_throttle > 0.0 or edit.min_brake < floor:
                    return PropertyResult(
                        prop,
                        False,
                        cases,
                        f"{m.symbol(sym)} in {state} outputs '{edit.describe()}' instead of "
                        f"throttle 0 and brake >= {floor:g}",
                        m.trace(state, (sym, dst, edit)),
                    )
    return PropertyResult(prop, True, cases)


def _determinism(m: _Machine, prop: Property) -> PropertyResult:
    cases = 0
    if m.stray:
        src, key, dst = m.stray[0]
        return PropertyResult(
            prop, False, cases, f"edge {src} -> {dst} has no valid symbol or target ({key!r})"
        )
    for state in sorted(
        m.succ, key=lambda s: (s not in m.parent, m.order.index(s) if s in m.parent else 0)
    ):
        for sym, targets in enumerate(m.succ[state]):
            cases += 1
            if len(targets) != 1:
                what = "no transition" if not targets else f"{len(targets)} transitions"
                trace = m.trace(state) if state in m.parent else ()
                return PropertyResult(
                    prop, False, cases, f"{state} has {what} on {m.symbol(sym)}", trace
                )
    return PropertyResult(prop, True, cases)


def _bounded_recovery(m: _Machine, prop: Property) -> PropertyResult:
    bound = m.spec.timing.recover_after
    nominal = m.nominal_symbols()
    # safe[k]: every path of at most k nominal symbols from the state visits NOMINAL
    safe = {m.initial}
    layers = [safe]
    for _ in range(bound):
        safe = safe | {
            s
            for s in m.succ
            if all(dst in safe for sym in nominal for dst, _ in m.succ[s][sym])
            and all(m.succ[s][sym] for sym in nominal)
        }
        layers.append(safe)
    cases = 0
    for state in m.order:
        if m.mode[state] != "auto" or m.level[state] not in (1, 2):
            continue
        cases += 1
        if state in safe:
            continue
        # witness: keep choosing a successor that is not yet safe
        more: list[tuple[int, str, Edit]] = []
        current = state
        for k in range(bound, 0, -1):
            choice = next(
                (
                    (sym, dst, edit)
                    for sym in nominal
                    for dst, edit in m.succ[current][sym]
                    if dst not in layers[k - 1]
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


def _handover_exit(m: _Machine, prop: Property) -> PropertyResult:
    cases = 0
    allowed = {"DISENGAGED": {"DISENGAGED"}, "L3": {"L3", "DISENGAGED"}}
    for state in m.order:
        if state not in allowed:
            continue
        for sym in range(m.n_symbols):
            if m.alphabet[sym].human != "none":
                continue
            for dst, edit in m.succ[state][sym]:
                cases += 1
                if dst not in allowed[state]:
                    return PropertyResult(
                        prop,
                        False,
                        cases,
                        f"{state} is left to {dst} on {m.symbol(sym)} without a human event",
                        m.trace(state, (sym, dst, edit)),
                    )
    return PropertyResult(prop, True, cases)


def _reachability(m: _Machine, prop: Property) -> PropertyResult:
    reached_levels = {m.level[s] for s in m.order if m.mode[s] == "auto"}
    missing = [f"L{n}" for n in (1, 2, 3) if n not in reached_levels]
    if missing:
        return PropertyResult(prop, False, 3, f"level(s) {', '.join(missing)} unreachable")
    dead = [s for s in m.succ if s not in m.parent]
    if dead:
        return PropertyResult(
            prop, False, len(m.succ), f"state(s) {', '.join(dead)} unreachable from NOMINAL"
        )
    return PropertyResult(prop, True, 3 + len(m.succ))


def _no_deadlock(m: _Machine, prop: Property) -> PropertyResult:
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


_CHECKS: dict[str, Callable[[_Machine, Property], PropertyResult]] = {
    "transparency": _transparency,
    "escalation_order": _escalation_order,
    "no_deescalation_under_anomaly": _no_deescalation,
    "nested_actions": _nested_actions,
    "restrictiveness": _restrictiveness,
    "same_step_reaction": _same_step_reaction,
    "determinism_totality": _determinism,
    "bounded_recovery": _bounded_recovery,
    "handover_exit": _handover_exit,
    "reachability": _reachability,
    "no_deadlock": _no_deadlock,
}


def check(
    automaton: Automaton,
    properties: Iterable[str] | None = None,
    graph: nx.MultiDiGraph | None = None,
) -> CheckReport:
    """Check the catalogue (or the named ``properties``) exhaustively on ``automaton``.

    ``graph`` defaults to ``automaton.graph``; pass another (e.g. a mutated copy) to check it
    against the same spec.
    """
    wanted = tuple(properties) if properties is not None else PROPERTY_IDS
    unknown = [p for p in wanted if p not in _CHECKS]
    if unknown:
        raise ValueError(f"unknown properties {unknown}; known: {', '.join(PROPERTY_IDS)}")
    machine = _Machine(automaton, graph if graph is not None else automaton.graph)
    results = tuple(_CHECKS[p.id](machine, p) for p in CATALOGUE if p.id in wanted)
    return CheckReport(
        spec_name=automaton.spec.name,
        spec_sha256=automaton.spec.sha256(),
        automaton_sha256=automaton.sha256(),
        states=len(machine.succ),
        symbols=machine.n_symbols,
        reachable=len(machine.order),
        results=results,
    )
