"""The oracle's judges: one per catalogue property, each deciding it on a flat table.

A :class:`TableJudgement` holds one table ``(next_state, edits)`` under judgement together
with the :class:`~deepguard.proofs.oracle.Oracle` that read the spec and classified the states
(by their level and mode) and the symbols. Each judge answers "is this property violated?" by
simulating the table forward (or backward) and applying its edits to probe commands.
:data:`JUDGES` maps every property id of the catalogue to its judge.

>>> from deepguard.proofs.catalogue import PROPERTY_IDS
>>> tuple(JUDGES) == PROPERTY_IDS
True
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from deepguard.enforcer import Command, Edit

from .oracle_reading import Asked

if TYPE_CHECKING:
    from .oracle import Oracle

#: Commands on which edits are compared (steer, throttle, brake).
PROBES: tuple[Command, ...] = tuple(
    Command(0.0, throttle, brake) for throttle in (0.0, 0.3, 1.0) for brake in (0.0, 0.5, 1.0)
)
#: the command that asks for everything: a brake step must cut it to throttle 0
FULL_THROTTLE = Command(0.0, 1.0, 0.0)
#: driving modes of a state (its StateInfo.mode)
AUTO, DISENGAGED, MANUAL = "auto", "disengaged", "manual"
#: human events of a symbol
NO_HUMAN_EVENT, TAKEOVER = "none", "takeover"


def safer_or_equal(strong: Edit, weak: Edit) -> bool:
    """``strong`` leaves no probe command with more throttle, less brake or fewer flags.

    >>> safer_or_equal(Edit(max_throttle=0.0, min_brake=0.8), Edit(max_throttle=0.1))
    True
    """
    if strong.warning < weak.warning or strong.handover < weak.handover:
        return False
    for probe in PROBES:
        a, b = strong.apply(probe), weak.apply(probe)
        if a.throttle > b.throttle or a.brake < b.brake:
            return False
    return True


def fits(edit: Edit, asked: Sequence[Asked]) -> bool:
    """``edit`` lets through no more of any probe than a level's actions ask (``asked``, one
    per probe of :data:`PROBES`), and raises every flag they raise.

    >>> fits(Edit(max_throttle=0.1), [Asked(min(p.throttle, 0.2), p.brake, False, False)
    ...                               for p in PROBES])
    True
    """
    for probe, wanted in zip(PROBES, asked):
        out = edit.apply(probe)
        if out.throttle > wanted.throttle or out.brake < wanted.brake:
            return False
        if wanted.warning > edit.warning or wanted.handover > edit.handover:
            return False
    return True


def table_is_total(
    n_states: int, n_symbols: int, next_state: Sequence[Sequence[int]], edits: Sequence[Any]
) -> bool:
    """Exactly one target state and one edit for every state and symbol.

    >>> table_is_total(1, 2, [[0, 0]], [[Edit(), Edit()]]), table_is_total(1, 2, [[0, 1]], [[]])
    (True, False)
    """
    if len(next_state) != n_states or len(edits) != n_states:
        return False
    for targets, outputs in zip(next_state, edits):
        if len(targets) != n_symbols or len(outputs) != n_symbols:
            return False
        if not all(isinstance(t, int) and 0 <= t < n_states for t in targets):
            return False
        if not all(isinstance(e, Edit) for e in outputs):
            return False
    return True


class TableJudgement:
    """One table under judgement: each ``*_violated`` method answers for one property."""

    def __init__(
        self, oracle: Oracle, next_state: Sequence[Sequence[int]], edits: Sequence[Sequence[Edit]]
    ) -> None:
        self.o = oracle
        self.next = next_state
        self.edits = edits
        self.reach = self.simulate(oracle.symbols)
        self.driven = [s for s in self.reach if oracle.mode[s] != MANUAL]

    def judges(self) -> list[tuple[str, Callable[[], bool]]]:
        """(property id, judge) in catalogue order."""
        return [(prop, getattr(self, method)) for prop, method in JUDGES.items()]

    def simulate(self, symbols: Sequence[int]) -> list[int]:
        """Every state the machine can be driven into from NOMINAL with these symbols."""
        seen = [False] * len(self.next)
        seen[self.o.initial] = True
        stack = [self.o.initial]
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
        floor = self.o.spec.brake_floor
        return all(
            out.throttle == 0.0 and out.brake >= floor for out in (edit.apply(p) for p in PROBES)
        )

    # -- 1 transparency, 2 escalation -----------------------------------------------------------
    def transparency_violated(self) -> bool:
        init, edits = self.o.initial, self.edits[self.o.initial]
        return any(
            self.next[init][a] != init
            or any(edits[a].apply(p) != p for p in PROBES)
            or edits[a].warning
            or edits[a].handover
            for a in self.o.nominal
        )

    def escalation_order_violated(self) -> bool:
        level = self.o.level
        for s in self.reach:
            row = self.next[s]
            if any(level[row[high]] < level[row[low]] for low, high in self.o.spec.band_raises):
                return True
        return False

    def no_deescalation_violated(self) -> bool:
        level = self.o.level
        return any(level[self.next[s][a]] < level[s] for s in self.driven for a in self.o.anomalous)

    def nested_actions_violated(self) -> bool:
        chain = [set(actions) for actions in self.o.spec.level_actions]
        return not all(low <= high for low, high in zip(chain, chain[1:]))

    def restrictiveness_violated(self) -> bool:
        o = self.o
        contexts: dict[int, dict[int, set[Edit]]] = {}
        for s in self.reach:
            for a in o.symbols:
                t = self.next[s][a]
                if o.mode[t] != MANUAL:
                    by_level = contexts.setdefault(o.spec.speed_context[a], {})
                    by_level.setdefault(o.level[t], set()).add(self.edits[s][a])
        return any(
            not safer_or_equal(strong, weak)
            for by_level in contexts.values()
            for i, low in enumerate(sorted(by_level))
            for high in sorted(by_level)[i + 1 :]
            for strong in by_level[high]
            for weak in by_level[low]
        )

    def actions_applied_violated(self) -> bool:
        # what each level's actions do to every probe, read from the spec's action list
        o = self.o
        judged: dict[tuple[Edit, int, int], bool] = {}
        for s in self.reach:
            for a in o.symbols:
                t = self.next[s][a]
                n = o.level[t]
                if n == 0 or o.mode[t] == MANUAL or t in o.healing:
                    continue
                key = (self.edits[s][a], n, o.spec.speed_context[a])
                if key not in judged:
                    judged[key] = fits(key[0], o.asked[n, key[2]])
                if not judged[key]:
                    return True
        return False

    def level_response_violated(self) -> bool:
        # the level the spec's triggers (and the fault floor) demand of each symbol
        o = self.o
        demanded = o.spec.demanded_level
        return any(
            o.level[self.next[s][a]] < demanded[a] for s in self.driven for a in o.no_takeover
        )

    def bounded_healing_violated(self) -> bool:
        # drive every run of anomalous steps into self-healing for warning_after + 1 steps
        o = self.o
        entered: set[int] = set()
        for s in self.driven:
            for a in o.anomalous:
                t = self.next[s][a]
                if t in o.healing:
                    if o.spec.heal_forbidden[a]:
                        return True
                    entered.add(t)
        for t in entered:
            run = {t}
            for _ in range(o.spec.heal_bound):
                run = {self.next[x][a] for x in run for a in o.anomalous} & o.healing
            if run:
                return True
        return False

    # -- 3 same-step reaction, 4 determinism ------------------------------------------------------
    def same_step_reaction_violated(self) -> bool:
        o = self.o
        floor = o.spec.brake_floor
        reacting = [a for a in o.no_takeover if o.spec.top_demanded[a]]
        for s in self.driven:
            for a in reacting:
                out = self.edits[s][a].apply(FULL_THROTTLE)
                if out.throttle != 0.0 or out.brake < floor:
                    return True
        return False

    def fail_safe_fault_violated(self) -> bool:
        o = self.o
        return any(
            o.mode[self.next[s][a]] != MANUAL and not self.brakes(self.edits[s][a])
            for s in self.reach
            for a in o.faulted
        )

    def determinism_totality_violated(self) -> bool:
        # a table holds one target and one edit per cell, so it is deterministic by its form;
        # total when it has a valid cell for every state and symbol (Oracle.judge asks this
        # first: the other judges need a total table to run)
        o = self.o
        return not table_is_total(len(o.level), len(o.alphabet), self.next, self.edits)

    # -- 5 modes and recovery ---------------------------------------------------------------------
    def bounded_recovery_violated(self) -> bool:
        # simulate every nominal sequence of length recover_after at once
        o = self.o
        bounds = o.spec.recovery_bounds
        for s in self.reach:
            if o.mode[s] != AUTO or o.level[s] not in bounds:
                continue
            frontier = {s}
            for _ in range(bounds[o.level[s]]):
                frontier = {self.next[x][a] for x in frontier for a in o.nominal} - {o.initial}
                if not frontier:
                    break
            if frontier:
                return True
        return False

    def recovery_dwell_violated(self) -> bool:
        # from every state where a recovering level starts to act, drive every calm sequence of
        # recover_after - 1 steps: the level must hold all along
        o = self.o
        bounds = o.spec.recovery_bounds
        starts: set[tuple[int, int]] = set()
        for s in self.driven:
            healing_source = o.level[s] == 0 or s in o.healing
            for a in o.anomalous:
                t = self.next[s][a]
                if o.mode[t] != AUTO or o.level[t] not in bounds:
                    continue
                if not (t in o.healing and healing_source):  # a tolerated transient
                    starts.add((t, o.level[t]))
        for t, level in starts:
            frontier = {t}
            for _ in range(bounds[level] - 1):
                frontier = {self.next[x][a] for x in frontier for a in o.calm}
                if any(o.level[x] < level for x in frontier):
                    return True
        return False

    def handover_exit_violated(self) -> bool:
        o = self.o
        allowed = {s: o.disengaged for s in o.disengaged}
        allowed.update({s: o.top_states | o.disengaged for s in o.top_states})
        return any(
            self.next[s][a] not in allowed[s]
            for s in self.reach
            if s in allowed
            for a in o.no_event
        )

    def manual_only_by_takeover_violated(self) -> bool:
        o = self.o
        return any(o.mode[self.next[s][a]] == MANUAL for s in self.driven for a in o.no_takeover)

    def takeover_honoured_violated(self) -> bool:
        o = self.o
        return any(o.mode[self.next[s][a]] != MANUAL for s in self.reach for a in o.takeovers)

    def safe_disengagement_violated(self) -> bool:
        o = self.o
        if not o.spec.disengages:
            return False
        top = o.spec.top_level
        return any(
            not self.edits[s][a].handover or not self.brakes(self.edits[s][a])
            for s in self.driven
            if o.level[s] == top
            for a in o.stopped_no_event
        )

    # -- 6 no dead parts, 7 outcomes --------------------------------------------------------------
    def reachability_violated(self) -> bool:
        o = self.o
        levels_reached = {o.level[s] for s in self.reach if o.mode[s] == AUTO}
        declared = set(range(1, o.spec.top_level + 1))
        return not declared <= levels_reached or len(self.reach) != len(self.next)

    def no_deadlock_violated(self) -> bool:
        # walk the table backwards from NOMINAL
        before: list[set[int]] = [set() for _ in self.next]
        for s, row in enumerate(self.next):
            for t in row:
                before[t].add(s)
        back = {self.o.initial}
        stack = [self.o.initial]
        while stack:
            for s in before[stack.pop()] - back:
                back.add(s)
                stack.append(s)
        return any(s not in back for s in self.reach)

    def outcome_safety_violated(self) -> bool:
        # drive the table with every input sequence that has no takeover event
        o = self.o
        danger = [a for a in o.no_takeover if not o.alphabet[a].stopped and o.spec.dangerous[a]]
        return any(
            not self.brakes(self.edits[s][a]) for s in self.simulate(o.no_takeover) for a in danger
        )


#: property id -> the name of its judge on :class:`TableJudgement`, in catalogue order
JUDGES: dict[str, str] = {
    "transparency": "transparency_violated",
    "escalation_order": "escalation_order_violated",
    "no_deescalation_under_anomaly": "no_deescalation_violated",
    "nested_actions": "nested_actions_violated",
    "restrictiveness": "restrictiveness_violated",
    "actions_applied": "actions_applied_violated",
    "level_response": "level_response_violated",
    "bounded_healing": "bounded_healing_violated",
    "same_step_reaction": "same_step_reaction_violated",
    "fail_safe_fault": "fail_safe_fault_violated",
    "determinism_totality": "determinism_totality_violated",
    "bounded_recovery": "bounded_recovery_violated",
    "recovery_dwell": "recovery_dwell_violated",
    "handover_exit": "handover_exit_violated",
    "manual_only_by_takeover": "manual_only_by_takeover_violated",
    "takeover_honoured": "takeover_honoured_violated",
    "safe_disengagement": "safe_disengagement_violated",
    "reachability": "reachability_violated",
    "no_deadlock": "no_deadlock_violated",
    "outcome_safety": "outcome_safety_violated",
}
