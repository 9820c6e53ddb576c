"""The checker's view of an automaton: its graph read into plain dictionaries, shortest-path
trees from NOMINAL, counterexample traces and per-property results.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> m = Machine(compile_spec(load_spec(shipped_spec_path())))
>>> m.order[:5]
['NOMINAL', 'L1.heal1', 'L1.r0', 'L2.r0', 'L3']
>>> render_trace(m.trace("L1.heal2"))
'NOMINAL --novelty=B1--> L1.heal1 --novelty=B1--> L1.heal2 [identity]'
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

from deepguard.enforcer import Automaton, Edit

from .catalogue import Property
from .facts import guard_facts

if TYPE_CHECKING:
    import networkx as nx

#: parent links of a shortest-path tree: state -> (previous state, symbol, edit) or None
Tree = dict[str, "tuple[str, int, Edit] | None"]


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


def render_trace(trace: Iterable[TraceStep]) -> str:
    """``NOMINAL --B1--> L1.heal1 --B3--> L3 [throttle<=0, ...]``."""
    steps = list(trace)
    if not steps:
        return ""
    text = steps[0].source
    for step in steps:
        text += f" --{step.symbol}--> {step.target}"
    return text + f" [{steps[-1].edit}]"


class Machine:
    """The graph read into plain dictionaries for fast exhaustive enumeration.

    ``succ[state][symbol]`` lists the ``(target, edit)`` pairs of the graph (exactly one in a
    deterministic, total machine); ``order`` is the breadth-first order of the states reachable
    from NOMINAL and ``parent`` its shortest-path tree.
    """

    def __init__(self, automaton: Automaton, graph: nx.MultiDiGraph | None = None) -> None:
        graph = graph if graph is not None else automaton.graph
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
        self.facts = guard_facts(automaton)
        self.fx = self.facts.symbols
        # symbol pairs that differ only in the band(s), lower first (for escalation order)
        self.band_pairs = list(self.facts.band_pairs)
        # plain symbols first (no fault, no human event, moving; then by band): of several
        # shortest counterexamples, the one a reader expects is found first
        keys = self.facts.plain_key
        self.plain_first = sorted(range(self.n_symbols), key=keys.__getitem__)
        self.refresh()

    def refresh(self) -> None:
        """Recompute the shortest-path tree from the initial state (after editing ``succ``)."""
        self.parent, self.order = self.tree(range(self.n_symbols))
        self.position = {state: i for i, state in enumerate(self.order)}

    def tree(self, symbols: Iterable[int]) -> tuple[Tree, list[str]]:
        """Breadth-first shortest-path tree from NOMINAL over the given symbols only, and the
        states it reaches in breadth-first order. Plain symbols are tried first, so the trace
        shown is ``--B3--> L3`` rather than the equally short ``--N+fault--> L3``."""
        wanted = set(symbols)
        allowed = [i for i in self.plain_first if i in wanted]
        parent: Tree = {self.initial: None}
        order = [self.initial]
        queue = deque([self.initial])
        while queue:
            state = queue.popleft()
            row = self.succ[state]
            for sym in allowed:
                for dst, edit in row[sym]:
                    if dst not in parent:
                        parent[dst] = (state, sym, edit)
                        order.append(dst)
                        queue.append(dst)
        return parent, order

    def symbol(self, sym: int) -> str:
        """Compact text of symbol ``sym`` (``B2+stopped``)."""
        return self.automaton.describe_symbol(sym)

    def path_to(self, state: str, parent: Tree | None = None) -> list[TraceStep]:
        """The shortest input trace from NOMINAL to ``state`` (in ``parent``'s tree)."""
        parent = self.parent if parent is None else parent
        steps: list[TraceStep] = []
        while parent[state] is not None:
            prev, sym, edit = parent[state]  # type: ignore[misc]
            steps.append(TraceStep(prev, self.symbol(sym), state, edit.describe()))
            state = prev
        return steps[::-1]

    def trace(
        self, state: str, *more: tuple[int, str, Edit], parent: Tree | None = None
    ) -> tuple[TraceStep, ...]:
        """The shortest trace to ``state`` followed by the steps ``more`` (symbol, target, edit)."""
        steps = self.path_to(state, parent)
        src = state
        for sym, dst, edit in more:
            steps.append(TraceStep(src, self.symbol(sym), dst, edit.describe()))
            src = dst
        return tuple(steps)

    def symbols(self, predicate: Callable[[int], bool]) -> list[int]:
        """The symbol indices that satisfy ``predicate``, plain symbols first."""
        return [i for i in self.plain_first if predicate(i)]

    def nominal_symbols(self) -> list[int]:
        """Band N, no fault, no human event (stopped or not)."""
        return self.symbols(lambda i: self.fx[i].nominal and self.fx[i].human == "none")

    def healing(self, state: str) -> bool:
        """A self-healing state of the first level (``L1.heal3``)."""
        return state in self.facts.heal_states
