"""A second, independent decision procedure for the property catalogue.

Where :mod:`deepguard.proofs.checker` reads the networkx graph, this oracle reads the flat
runtime table (what the :class:`~deepguard.enforcer.Enforcer` executes), simulates it forward,
and judges edits by their effect on probe commands rather than by comparing their fields. It
exists to validate the checker: mutation testing counts a mutant as *breaking a property* when
this oracle says so, and the checker must catch every such mutant (and flag no other).

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> automaton = compile_spec(load_spec(shipped_spec_path()))
>>> table = automaton.table
>>> violations(automaton, table.next_state, [[table.edits[o] for o in row] for row in table.output])
set()
"""

from __future__ import annotations

from collections.abc import Sequence

from deepguard.enforcer import Automaton, Command, Edit

#: Commands on which edits are compared (steer, throttle, brake).
PROBES: tuple[Command, ...] = tuple(
    Command(0.0, throttle, brake) for throttle in (0.0, 0.3, 1.0) for brake in (0.0, 0.5, 1.0)
)


def _safer_or_equal(strong: Edit, weak: Edit) -> bool:
    """``strong`` leaves no probe command with more throttle, less brake or fewer flags."""
    if strong.warning < weak.warning or strong.handover < weak.handover:
        return False
    for probe in PROBES:
        a, b = strong.apply(probe), weak.apply(probe)
        if a.throttle > b.throttle or a.brake < b.brake:
            return False
    return True


def violations(
    automaton: Automaton,
    next_state: Sequence[Sequence[int]],
    edits: Sequence[Sequence[Edit]],
    *,
    first_only: bool = False,
) -> set[str]:
    """Ids of the properties that the table ``(next_state, edits)`` violates.

    ``next_state[s][a]`` is the index of the state reached from state ``s`` on symbol ``a``;
    ``edits[s][a]`` the edit output on that step. With ``first_only`` the search stops at the
    first violation found (enough to know that a mutant breaks something).
    """
    return Oracle(automaton).violations(next_state, edits, first_only=first_only)


class Oracle:
    """The oracle for one automaton's states and alphabet (tables may vary, e.g. mutants)."""

    def __init__(self, automaton: Automaton) -> None:
        self.automaton = automaton
        alphabet = automaton.alphabet
        self.eff = [automaton.effective_zone(sym) for sym in alphabet]
        # (lower, higher) symbol pairs that differ in the band only
        self.pairs = [
            (a, b)
            for a, sa in enumerate(alphabet)
            for b, sb in enumerate(alphabet)
            if sa.zone < sb.zone and sa[1:] == sb[1:]
        ]

    def violations(
        self,
        next_state: Sequence[Sequence[int]],
        edits: Sequence[Sequence[Edit]],
        *,
        first_only: bool = False,
    ) -> set[str]:
        """See :func:`violations`."""
        return _violations(self, next_state, edits, first_only)


def _violations(
    oracle: Oracle,
    next_state: Sequence[Sequence[int]],
    edits: Sequence[Sequence[Edit]],
    first_only: bool,
) -> set[str]:
    automaton = oracle.automaton
    found: set[str] = set()
    spec = automaton.spec
    states = automaton.states
    alphabet = automaton.alphabet
    level = [s.level for s in states]
    mode = [s.mode for s in states]
    names = [s.name for s in states]
    init = names.index(automaton.initial)
    n_sym = len(alphabet)
    eff = oracle.eff
    top = len(automaton.zones) - 1
    nominal = [a for a, sym in enumerate(alphabet) if eff[a] == 0 and sym.human == "none"]
    nominal = [a for a in nominal if not alphabet[a].fault]

    def flag(prop: str) -> bool:
        found.add(prop)
        return first_only

    # forward simulation: every state the machine can be driven into
    seen = [False] * len(states)
    seen[init] = True
    stack = [init]
    while stack:
        s = stack.pop()
        for t in next_state[s]:
            if not seen[t]:
                seen[t] = True
                stack.append(t)
    reach = [s for s in range(len(states)) if seen[s]]

    identity_probe = all(edits[init][a].apply(p) == p for a in nominal for p in PROBES)
    if (
        any(next_state[init][a] != init for a in nominal)
        or not identity_probe
        or any(edits[init][a].warning or edits[init][a].handover for a in nominal)
    ):
        if flag("transparency"):
            return found

    for s in reach:
        row = next_state[s]
        if any(level[row[b]] < level[row[a]] for a, b in oracle.pairs):
            if flag("escalation_order"):
                return found
        if mode[s] != "manual":
            for a in range(n_sym):
                if eff[a] > 0 and alphabet[a].human != "takeover" and level[row[a]] < level[s]:
                    if flag("no_deescalation_under_anomaly"):
                        return found
                    break
            floor = spec.actions.emergency_brake.min_brake
            for a in range(n_sym):
                if eff[a] == top and alphabet[a].human != "takeover":
                    out = edits[s][a].apply(Command(0.0, 1.0, 0.0))
                    if out.throttle != 0.0 or out.brake < floor:
                        if flag("same_step_reaction"):
                            return found
                        break

    lv = spec.levels
    if not (set(lv.L1.actions) <= set(lv.L2.actions) <= set(lv.L3.actions)):
        if flag("nested_actions"):
            return found

    by_level: dict[int, set[Edit]] = {}
    for s in reach:
        for a in range(n_sym):
            t = next_state[s][a]
            if mode[t] != "manual":
                by_level.setdefault(level[t], set()).add(edits[s][a])
    order = sorted(by_level)
    if any(
        not _safer_or_equal(strong, weak)
        for i, low in enumerate(order)
        for high in order[i + 1 :]
        for strong in by_level[high]
        for weak in by_level[low]
    ):
        if flag("restrictiveness"):
            return found

    # bounded recovery: simulate every nominal sequence of length recover_after at once
    bound = spec.timing.recover_after
    for s in reach:
        if mode[s] != "auto" or level[s] not in (1, 2):
            continue
        frontier = {s}
        for _ in range(bound):
            frontier = {next_state[x][a] for x in frontier for a in nominal} - {init}
            if not frontier:
                break
        if frontier:
            if flag("bounded_recovery"):
                return found
            break

    allowed = {"DISENGAGED": {"DISENGAGED"}, "L3": {"L3", "DISENGAGED"}}
    for s in reach:
        if names[s] in allowed:
            for a in range(n_sym):
                if alphabet[a].human == "none" and names[next_state[s][a]] not in allowed[names[s]]:
                    if flag("handover_exit"):
                        return found
                    break

    levels_reached = {level[s] for s in reach if mode[s] == "auto"}
    if not {1, 2, 3} <= levels_reached or len(reach) != len(states):
        if flag("reachability"):
            return found

    back = {init}
    changed = True
    while changed:
        changed = False
        for s in reach:
            if s not in back and any(t in back for t in next_state[s]):
                back.add(s)
                changed = True
    if any(s not in back for s in reach):
        flag("no_deadlock")
    return found
