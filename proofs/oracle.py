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

from collections.abc import Callable, Sequence

from deepguard.enforcer import Automaton, Command, Edit
from deepguard.specs import SpecV2

from .facts import guard_facts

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
        spec = automaton.spec
        alphabet = automaton.alphabet
        self.alphabet = alphabet
        v1 = not isinstance(spec, SpecV2)
        self.eff = [automaton.effective_zone(sym) for sym in alphabet] if v1 else []
        # (lower, higher) symbol pairs that differ in the band only
        self.pairs = [
            (a, b)
            for a, sa in enumerate(alphabet)
            for b, sb in enumerate(alphabet)
            if v1 and sa.zone < sb.zone and sa[1:] == sb[1:]
        ]
        self.level = [s.level for s in automaton.states]
        self.mode = [s.mode for s in automaton.states]
        self.names = [s.name for s in automaton.states]
        self.init = self.names.index(automaton.initial)
        self.top = len(automaton.zones) - 1
        self.floor = spec.actions.emergency_brake.min_brake if v1 else 0.0
        self.symbols = range(len(alphabet))
        self.nominal = [
            a
            for a, sym in enumerate(alphabet)
            if sym.human == "none"
            and not sym.fault
            and (self.eff[a] == 0 if v1 else not any(sym.bands))
        ]
        self.no_takeover = [a for a, sym in enumerate(alphabet) if sym.human != "takeover"]
        if isinstance(spec, SpecV2):
            self._read_v2(automaton)
        else:
            self._read_v1(automaton)

    def _read_v1(self, automaton: Automaton) -> None:
        """The v1 judgement inputs, read from the v1 spec by this module's own code."""
        spec, alphabet = automaton.spec, automaton.alphabet
        order = ("N", "B1", "B2", "B3")

        def rank(zone: str) -> int:
            return order.index(zone.rstrip("+"))

        triggers = [(n, rank(spec.levels.by_number(n).trigger)) for n in (1, 2, 3)]
        wanted = [
            max([n for n, r in triggers if r <= rank(zone)] or [0]) for zone in automaton.zones
        ]
        self.need = [wanted[e] for e in self.eff]
        self.anom = [e > 0 for e in self.eff]
        self.topsym = [e == self.top for e in self.eff]
        self.no_heal = [automaton.zones[e] == "B1+" for e in self.eff]
        self.danger = [sym.zone == self.top or sym.fault for sym in alphabet]
        self.context = [0] * len(alphabet)
        self.level_actions = [spec.levels.by_number(n).actions for n in (1, 2, 3)]
        self.heal_bound = spec.timing.warning_after
        self.recover = {1: spec.timing.recover_after, 2: spec.timing.recover_after}
        self.top_state, self.top_level = "L3", 3
        self.disengages = "safe_disengagement" in spec.levels.L3.actions
        params = spec.actions

        def asked(number: int, probe: Command, _a: int) -> tuple[float, float, bool]:
            actions = spec.levels.by_number(number).actions
            throttle, brake = probe.throttle, probe.brake
            for action in ("speed_reduction", "emergency_brake"):
                if action in actions:
                    p = getattr(params, action)
                    throttle, brake = min(throttle, p.max_throttle), max(brake, p.min_brake)
            return throttle, brake, "lane_departure_warning" in actions

        self.asked = asked

    def _read_v2(self, automaton: Automaton) -> None:
        """The v2 judgement inputs: the spec's per-symbol semantics (demanded level etc.)."""
        facts = guard_facts(automaton)
        fx = facts.symbols
        self.need = [f.demand for f in fx]
        self.anom = [f.anomalous for f in fx]
        self.topsym = [f.top for f in fx]
        self.no_heal = [f.no_heal for f in fx]
        self.danger = [f.danger for f in fx]
        self.context = [f.context for f in fx]
        self.pairs = list(facts.band_pairs)
        self.level_actions = list(facts.level_actions)
        self.heal_bound = facts.heal_bound
        self.recover = dict(facts.recover)
        self.top_state, self.top_level = facts.top_state, facts.top
        self.disengages = facts.disengages
        self.floor = facts.brake.min_brake

        def asked(number: int, probe: Command, a: int) -> tuple[float, float, bool]:
            edit = facts.declared(number, a)
            out = edit.apply(probe)
            return out.throttle, out.brake, edit.warning

        self.asked = asked

    def violations(
        self,
        next_state: Sequence[Sequence[int]],
        edits: Sequence[Sequence[Edit]],
        *,
        first_only: bool = False,
    ) -> set[str]:
        """See :func:`violations`."""
        run = _Run(self, next_state, edits)
        found: set[str] = set()
        for prop, violated in run.judges():
            if violated():
                found.add(prop)
                if first_only:
                    break
        return found


class _Run:
    """One table under judgement: each ``_x`` method answers "is property x violated?"."""

    def __init__(
        self,
        oracle: Oracle,
        next_state: Sequence[Sequence[int]],
        edits: Sequence[Sequence[Edit]],
    ) -> None:
        self.o = oracle
        self.next = next_state
        self.edits = edits
        self.reach = self.simulate(oracle.symbols)

    def judges(self) -> list[tuple[str, Callable[[], bool]]]:
        """(property id, judge) in catalogue order."""
        return [
            ("transparency", self._transparency),
            ("escalation_order", self._escalation_order),
            ("no_deescalation_under_anomaly", self._no_deescalation),
            ("nested_actions", self._nested_actions),
            ("restrictiveness", self._restrictiveness),
            ("actions_applied", self._actions_applied),
            ("level_response", self._level_response),
            ("bounded_healing", self._bounded_healing),
            ("same_step_reaction", self._same_step_reaction),
            ("fail_safe_fault", self._fail_safe_fault),
            ("bounded_recovery", self._bounded_recovery),
            ("recovery_dwell", self._recovery_dwell),
            ("handover_exit", self._handover_exit),
            ("manual_only_by_takeover", self._manual_only_by_takeover),
            ("takeover_honoured", self._takeover_honoured),
            ("safe_disengagement", self._safe_disengagement),
            ("reachability", self._reachability),
            ("no_deadlock", self._no_deadlock),
            ("outcome_safety", self._outcome_safety),
        ]

    def simulate(self, symbols: Sequence[int]) -> list[int]:
        """Every state the machine can be driven into from NOMINAL with these symbols."""
        seen = [False] * len(self.next)
        seen[self.o.init] = True
        stack = [self.o.init]
        while stack:
            s = stack.pop()
            for a in symbols:
                t = self.next[s][a]
                if not seen[t]:
                    seen[t] = True
                    stack.append(t)
        return [s for s in range(len(self.next)) if seen[s]]

    def brakes(self, edit: Edit) -> bool:
        """Every probe command comes out with throttle 0 and at least the emergency brake."""
        return all(
            out.throttle == 0.0 and out.brake >= self.o.floor
            for out in (edit.apply(p) for p in PROBES)
        )

    def _transparency(self) -> bool:
        o, init = self.o, self.o.init
        return (
            any(self.next[init][a] != init for a in o.nominal)
            or not all(self.edits[init][a].apply(p) == p for a in o.nominal for p in PROBES)
            or any(self.edits[init][a].warning or self.edits[init][a].handover for a in o.nominal)
        )

    def _escalation_order(self) -> bool:
        level = self.o.level
        for s in self.reach:
            row = self.next[s]
            if any(level[row[b]] < level[row[a]] for a, b in self.o.pairs):
                return True
        return False

    def _no_deescalation(self) -> bool:
        o = self.o
        for s in self.reach:
            if o.mode[s] == "manual":
                continue
            for a in o.symbols:
                anomalous = o.anom[a] and o.alphabet[a].human != "takeover"
                if anomalous and o.level[self.next[s][a]] < o.level[s]:
                    return True
        return False

    def _nested_actions(self) -> bool:
        chain = [set(actions) for actions in self.o.level_actions]
        return not all(low <= high for low, high in zip(chain, chain[1:]))

    def _restrictiveness(self) -> bool:
        o = self.o
        contexts: dict[int, dict[int, set[Edit]]] = {}
        for s in self.reach:
            for a in o.symbols:
                t = self.next[s][a]
                if o.mode[t] != "manual":
                    by_level = contexts.setdefault(o.context[a], {})
                    by_level.setdefault(o.level[t], set()).add(self.edits[s][a])
        return any(
            not _safer_or_equal(strong, weak)
            for by_level in contexts.values()
            for i, low in enumerate(sorted(by_level))
            for high in sorted(by_level)[i + 1 :]
            for strong in by_level[high]
            for weak in by_level[low]
        )

    def _actions_applied(self) -> bool:
        # what each level's actions do to a probe, read from the spec's action list
        o = self.o
        asked = o.asked
        for s in self.reach:
            for a in o.symbols:
                t = self.next[s][a]
                n, edit = o.level[t], self.edits[s][a]
                if n == 0 or o.mode[t] == "manual" or ".heal" in o.names[t]:
                    continue
                for probe in PROBES:
                    throttle, brake, warning = asked(n, probe, a)
                    out = edit.apply(probe)
                    if out.throttle > throttle or out.brake < brake or warning > edit.warning:
                        return True
        return False

    def _level_response(self) -> bool:
        # the level a band asks for: the highest level whose trigger is not above the band
        o = self.o
        return any(
            o.level[self.next[s][a]] < o.need[a]
            for s in self.reach
            if o.mode[s] != "manual"
            for a in o.no_takeover
        )

    def _bounded_healing(self) -> bool:
        # drive every run of anomalous steps into self-healing for warning_after + 1 steps
        o = self.o
        bound = o.heal_bound
        healing = {s for s, name in enumerate(o.names) if ".heal" in name}
        anomalous = [a for a in o.no_takeover if o.anom[a]]
        entered: set[int] = set()
        for s in self.reach:
            if o.mode[s] == "manual":
                continue
            for a in anomalous:
                t = self.next[s][a]
                if t in healing:
                    if o.no_heal[a]:
                        return True
                    entered.add(t)
        for t in entered:
            run = {t}
            for _ in range(bound):
                run = {self.next[x][a] for x in run for a in anomalous} & healing
            if run:
                return True
        return False

    def _same_step_reaction(self) -> bool:
        o = self.o
        for s in self.reach:
            if o.mode[s] == "manual":
                continue
            for a in o.symbols:
                if o.topsym[a] and o.alphabet[a].human != "takeover":
                    out = self.edits[s][a].apply(Command(0.0, 1.0, 0.0))
                    if out.throttle != 0.0 or out.brake < o.floor:
                        return True
        return False

    def _fail_safe_fault(self) -> bool:
        o = self.o
        faulted = [a for a in o.symbols if o.alphabet[a].fault]
        return any(
            o.mode[self.next[s][a]] != "manual" and not self.brakes(self.edits[s][a])
            for s in self.reach
            for a in faulted
        )

    def _bounded_recovery(self) -> bool:
        # simulate every nominal sequence of length recover_after at once
        o = self.o
        for s in self.reach:
            if o.mode[s] != "auto" or o.level[s] not in o.recover:
                continue
            frontier = {s}
            for _ in range(o.recover[o.level[s]]):
                frontier = {self.next[x][a] for x in frontier for a in o.nominal} - {o.init}
                if not frontier:
                    break
            if frontier:
                return True
        return False

    def _recovery_dwell(self) -> bool:
        # from every state where L1/L2 starts to act, drive every calm sequence of
        # recover_after - 1 steps: the level must hold all along
        o = self.o
        calm = [
            a
            for a in o.symbols
            if not o.anom[a] and not o.alphabet[a].fault and o.alphabet[a].human != "takeover"
        ]
        starts: set[tuple[int, int]] = set()
        for s in self.reach:
            if o.mode[s] == "manual":
                continue
            for a in o.symbols:
                if not o.anom[a] or o.alphabet[a].human == "takeover":
                    continue
                t = self.next[s][a]
                if o.mode[t] != "auto" or o.level[t] not in o.recover:
                    continue
                tolerated = ".heal" in o.names[t] and (o.level[s] == 0 or ".heal" in o.names[s])
                if not tolerated:
                    starts.add((t, o.level[t]))
        for t, level in starts:
            frontier = {t}
            for _ in range(o.recover[level] - 1):
                frontier = {self.next[x][a] for x in frontier for a in calm}
                if any(o.level[x] < level for x in frontier):
                    return True
        return False

    def _handover_exit(self) -> bool:
        o = self.o
        allowed = {"DISENGAGED": {"DISENGAGED"}, o.top_state: {o.top_state, "DISENGAGED"}}
        for s in self.reach:
            if o.names[s] in allowed:
                for a in o.symbols:
                    target = o.names[self.next[s][a]]
                    if o.alphabet[a].human == "none" and target not in allowed[o.names[s]]:
                        return True
        return False

    def _manual_only_by_takeover(self) -> bool:
        o = self.o
        return any(
            o.mode[s] != "manual" and o.mode[self.next[s][a]] == "manual"
            for s in self.reach
            for a in o.no_takeover
        )

    def _takeover_honoured(self) -> bool:
        o = self.o
        takeovers = [a for a in o.symbols if o.alphabet[a].human == "takeover"]
        return any(o.mode[self.next[s][a]] != "manual" for s in self.reach for a in takeovers)

    def _safe_disengagement(self) -> bool:
        o = self.o
        if not o.disengages:
            return False
        held = [a for a in o.symbols if o.alphabet[a].stopped and o.alphabet[a].human == "none"]
        for s in self.reach:
            if o.level[s] == o.top_level and o.mode[s] != "manual":
                for a in held:
                    edit = self.edits[s][a]
                    if not edit.handover or not self.brakes(edit):
                        return True
        return False

    def _reachability(self) -> bool:
        o = self.o
        levels_reached = {o.level[s] for s in self.reach if o.mode[s] == "auto"}
        wanted = set(range(1, o.top_level + 1))
        return not wanted <= levels_reached or len(self.reach) != len(self.next)

    def _no_deadlock(self) -> bool:
        # walk the table backwards from NOMINAL
        before: list[set[int]] = [set() for _ in self.next]
        for s, row in enumerate(self.next):
            for t in row:
                before[t].add(s)
        back = {self.o.init}
        stack = [self.o.init]
        while stack:
            for s in before[stack.pop()] - back:
                back.add(s)
                stack.append(s)
        return any(s not in back for s in self.reach)

    def _outcome_safety(self) -> bool:
        # drive the table with every input sequence that has no takeover event
        o = self.o
        danger = [a for a in o.no_takeover if not o.alphabet[a].stopped and o.danger[a]]
        return any(
            not self.brakes(self.edits[s][a]) for s in self.simulate(o.no_takeover) for a in danger
        )
