"""Decision of ``bounded_healing``: self-healing episodes stay short, also when the anomaly is
intermittent (issue 19).

A *self-healing episode* is a stretch of steps spent in the first level's self-healing states
(identity output), from the step that enters them until the step that leaves them. The property
asks three things of every episode reachable from NOMINAL (no takeover):

* an episode starts only from NOMINAL: once a level acts (or the human drives), the guard
  never falls back to self-healing (identity output) on a later step;
* a step at or above the warn cut (the first level's ``heal_unless``, v1's ``B1+``) never ends
  in a self-healing state;
* at most ``warning_after`` anomalous steps end in self-healing states during one episode,
  consecutive or not — a longest path over the self-healing states, anomalous steps weighing
  one, calm steps nothing (``inf`` when an anomalous step lies on a cycle);
* the episode returns to NOMINAL (level 0) only after ``GuardSpec.heal_forget()`` (the first
  level's ``recover_after``, at least 0.5 s) consecutive calm steps (band N, no fault, no
  takeover): an anomalous step restarts the count, a fault that demands nothing leaves it as
  it is. A calm frame between two anomalous ones no
  longer resets the tolerance, so a verdict alternating B1 / N is warned about like a lasting B1.

Both run in time linear in the transitions of the self-healing states.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> from .catalogue import CATALOGUE
>>> m = Machine(compile_spec(load_spec(shipped_spec_path())))
>>> bounded_healing(m, next(p for p in CATALOGUE if p.id == "bounded_healing")).holds
True
"""

from __future__ import annotations

import math
from collections import deque

from deepguard.enforcer import Edit

from .catalogue import Property
from .machine import Machine, PropertyResult

Step = tuple[str, int, str, Edit]


class _Kinds:
    """The symbols an episode distinguishes: anomalous, calm, and the rest (a fault that
    demands nothing); takeovers end every episode and are left out."""

    def __init__(self, m: Machine) -> None:
        alphabet = m.alphabet
        plain = m.symbols(lambda i: alphabet[i].human != "takeover")
        self.anomalous = [i for i in plain if m.fx[i].anomalous]
        self.calm = [i for i in plain if not m.fx[i].anomalous and not m.fx[i].fault]
        self.other = [i for i in plain if not m.fx[i].anomalous and m.fx[i].fault]
        self.all = plain


def _most_tolerated(m: Machine, kinds: _Kinds) -> dict[str, float]:
    """For every self-healing state: the most anomalous steps that can still end in
    self-healing states after it, within the same episode (``inf``: unbounded)."""
    import networkx as nx  # the checker's graph library; importing deepguard.proofs needs none

    healing = [s for s in m.succ if m.healing(s)]
    graph = nx.DiGraph()
    graph.add_nodes_from(healing)
    weight = dict.fromkeys(kinds.anomalous, 1)
    for state in healing:
        for sym in kinds.all:
            for dst, _ in m.succ[state][sym]:
                if m.healing(dst):
                    w = weight.get(sym, 0)
                    if graph.has_edge(state, dst):
                        w = max(w, graph.edges[state, dst]["w"])
                    graph.add_edge(state, dst, w=w)
    condensed = nx.condensation(graph)
    members = condensed.graph["mapping"]
    unbounded = {
        c
        for c in condensed.nodes
        if any(w for _, _, w in graph.subgraph(condensed.nodes[c]["members"]).edges(data="w"))
    }
    most: dict[int, float] = {}
    for c in reversed(list(nx.topological_sort(condensed))):
        best = math.inf if c in unbounded else 0.0
        for u in condensed.nodes[c]["members"]:
            for v in graph.successors(u):
                if members[v] != c:
                    best = max(best, graph.edges[u, v]["w"] + most[members[v]])
        most[c] = best
    return {s: most[members[s]] for s in healing}


def _entries(m: Machine, kinds: _Kinds) -> list[Step]:
    """Reachable steps from a state outside self-healing into it."""
    return [
        (state, sym, dst, edit)
        for state in m.order
        if not m.healing(state)
        for sym in kinds.all
        for dst, edit in m.succ[state][sym]
        if m.healing(dst)
    ]


def _longest_witness(
    m: Machine, kinds: _Kinds, most: dict[str, float], entry: Step, bound: int
) -> list[tuple[int, str, Edit]]:
    """An episode that tolerates more than ``bound`` anomalous steps, step by step."""
    anomalous = set(kinds.anomalous)
    steps = [(entry[1], entry[2], entry[3])]
    count = int(entry[1] in anomalous)
    current = entry[2]
    for _ in range(4 * (bound + 2) + len(most)):
        if count > bound:
            break
        options = [
            ((sym in anomalous) + most[dst], sym in anomalous, sym, dst, edit)
            for sym in kinds.all
            for dst, edit in m.succ[current][sym]
            if m.healing(dst)
        ]
        if not options:
            break
        _, anomalous_step, sym, dst, edit = max(options, key=lambda o: (o[0], o[1]))
        steps.append((sym, dst, edit))
        count += anomalous_step
        current = dst
    return steps


def _calm_runs(
    m: Machine, kinds: _Kinds, entries: list[Step]
) -> tuple[dict[str, int], dict[str, Step]]:
    """For every self-healing state: the fewest consecutive calm steps an episode can have
    taken since its last anomalous step when it is in that state, and the step that led there
    on such an episode (a 0-1 breadth-first search from the entries and the anomalous steps)."""
    calm = set(kinds.calm)
    runs: dict[str, int] = {}
    via: dict[str, Step] = {}
    queue: deque[str] = deque()

    def offer(run: int, step: Step) -> None:
        dst = step[2]
        if dst not in runs or run < runs[dst]:
            runs[dst], via[dst] = run, step
            (queue.append if run else queue.appendleft)(dst)

    restarts = [
        (state, sym, dst, edit)
        for state in m.order
        if m.healing(state)
        for sym in kinds.anomalous
        for dst, edit in m.succ[state][sym]
        if m.healing(dst)
    ]
    for root in sorted((*entries, *restarts), key=lambda step: step[1] in calm):
        offer(int(root[1] in calm), root)
    done: set[str] = set()
    while queue:
        state = queue.popleft()
        if state in done:
            continue
        done.add(state)
        for sym in (*kinds.calm, *kinds.other):
            for dst, edit in m.succ[state][sym]:
                if m.healing(dst):
                    offer(runs[state] + (sym in calm), (state, sym, dst, edit))
    return runs, via


def _episode_steps(via: dict[str, Step], state: str, anomalous: set[int]) -> list[Step]:
    """The steps that led to ``state`` since the episode's last anomalous step (or entry)."""
    steps: list[Step] = []
    while state in via:
        step = via[state]
        steps.append(step)
        if step[1] in anomalous or step[0] not in via or len(steps) > len(via):
            break
        state = step[0]
    return steps[::-1]


def bounded_healing(m: Machine, prop: Property) -> PropertyResult:
    """Self-healing episodes tolerate at most ``warning_after`` anomalous steps, none at or
    above the warn cut, and end towards NOMINAL only after a full calm period."""
    kinds = _Kinds(m)
    bound, forget = m.facts.heal_bound, m.facts.heal_forget
    entries = _entries(m, kinds)
    cases = 0
    for state in m.order:  # the warn cut: never self-heal at or above it
        if m.mode[state] == "manual":
            continue
        for sym in kinds.anomalous:
            for dst, edit in m.succ[state][sym]:
                cases += 1
                if m.healing(dst) and m.fx[sym].no_heal:
                    why = f"{m.symbol(sym)} is at or above the warn cut but {dst} self-heals"
                    return PropertyResult(prop, False, cases, why, m.trace(state, (sym, dst, edit)))
    late = next((entry for entry in entries if entry[0] != m.initial), None)
    if late is not None:
        state, sym, dst, edit = late
        why = (
            f"{m.symbol(sym)} in {state} falls back to self-healing ({dst}, identity output): "
            "an episode starts only from NOMINAL, before any level acts"
        )
        return PropertyResult(prop, False, cases + 1, why, m.trace(state, (sym, dst, edit)))
    most = _most_tolerated(m, kinds)
    anomalous = set(kinds.anomalous)
    for entry in entries:
        cases += 1
        total = (entry[1] in anomalous) + most[entry[2]]
        if total > bound:
            why = (
                f"{m.symbol(entry[1])} in {entry[0]} starts a self-healing episode that can "
                f"tolerate {total:g} anomalous steps without acting (warning_after is {bound})"
            )
            steps = _longest_witness(m, kinds, most, entry, bound)
            return PropertyResult(prop, False, cases, why, m.trace(entry[0], *steps))
    return _forgetting(m, prop, kinds, entries, forget, cases)


def _forgetting(
    m: Machine, prop: Property, kinds: _Kinds, entries: list[Step], forget: int, cases: int
) -> PropertyResult:
    """No episode returns to NOMINAL (level 0) before ``forget`` consecutive calm steps."""
    runs, via = _calm_runs(m, kinds, entries)
    calm, anomalous = set(kinds.calm), set(kinds.anomalous)
    for state in sorted(runs, key=runs.__getitem__):
        for sym in (*kinds.calm, *kinds.other):
            for dst, edit in m.succ[state][sym]:
                if m.healing(dst) or m.level[dst] != 0 or m.mode[dst] == "manual":
                    continue
                cases += 1
                calm_steps = runs[state] + (sym in calm)
                if calm_steps >= forget:
                    continue
                why = (
                    f"{m.symbol(sym)} in {state} ends a self-healing episode towards {dst} "
                    f"after {calm_steps} calm step(s): the tolerated anomalies are forgotten "
                    f"before {forget} (max(the first level's recover_after, 0.5 s))"
                )
                path = _episode_steps(via, state, anomalous)
                steps = [(s, d, e) for _, s, d, e in path] + [(sym, dst, edit)]
                return PropertyResult(prop, False, cases, why, m.trace(path[0][0], *steps))
    return PropertyResult(prop, True, cases)
