"""The oracle's judges: one per catalogue property, each deciding it on a flat table.

A :class:`TableJudgement` holds one table ``(next_state, edits)`` under judgement together
with the :class:`~deepguard.proofs.oracle.Oracle` that read the spec and classified the states
(by their level and mode) and the symbols (:class:`~deepguard.proofs.oracle_table.TableBase`).
Each judge answers "is this property violated?" by simulating the table forward (or backward)
and applying its edits to probe commands; self-healing is judged in
:mod:`~deepguard.proofs.oracle_healing`, the step properties of issue 19 in
:mod:`~deepguard.proofs.oracle_safety`, and the properties of the spec itself, once per spec,
in :mod:`~deepguard.proofs.oracle_spec`. :data:`JUDGES` maps every property id of the catalogue
to its judge.

>>> from deepguard.proofs.catalogue import PROPERTY_IDS
>>> tuple(JUDGES) == PROPERTY_IDS
True
"""

from __future__ import annotations

from collections.abc import Callable

from deepguard.enforcer import Edit

from .oracle_healing import HealingJudges
from .oracle_resume import ResumeJudges
from .oracle_safety import SafetyJudges
from .oracle_spec import FULL_THROTTLE, PROBES
from .oracle_table import (
    AUTO,
    DISENGAGED,
    MANUAL,
    TAKEOVER,
    fits,
    safer_or_equal,
    table_is_total,
)

__all__ = [
    "AUTO",
    "DISENGAGED",
    "JUDGES",
    "MANUAL",
    "PROBES",
    "TAKEOVER",
    "TableJudgement",
    "table_is_total",
]


class TableJudgement(HealingJudges, SafetyJudges, ResumeJudges):
    """One table under judgement: each ``*_violated`` method answers for one property (those of
    self-healing and of the issue-19 step properties live in their own modules)."""

    def judges(self) -> list[tuple[str, Callable[[], bool]]]:
        """(property id, judge) in catalogue order."""
        return [(prop, getattr(self, method)) for prop, method in JUDGES.items()]

    # -- 1 transparency, 2 escalation -----------------------------------------------------------
    def transparency_violated(self) -> bool:
        initial = self.oracle.initial
        return any(
            target != initial
            or any(edit.apply(p) != p for p in PROBES)
            or edit.warning
            or edit.handover
            for _, _, target, edit in self.steps([initial], self.oracle.nominal_symbols)
        )

    def escalation_order_violated(self) -> bool:
        # a higher band on one signal, or a higher speed zone, all else equal
        level_of = self.oracle.level_of
        raises = self.reading.band_raises + self.reading.speed_raises
        mode_of = self.oracle.mode_of
        for state in self.reachable:
            row = self.next_state[state]
            manual = mode_of[state] == MANUAL  # the human keeping the car lowers no level
            if any(
                level_of[row[high]] < level_of[row[low]]
                and not (manual and mode_of[row[high]] == MANUAL)
                for low, high in raises
            ):
                return True
        return False

    def no_deescalation_violated(self) -> bool:
        level_of = self.oracle.level_of
        return any(
            level_of[target] < level_of[state]
            for state, _, target, _ in self.steps(self.guarded, self.oracle.anomalous_symbols)
        )

    def levels_restrict_violated(self) -> bool:
        return self.oracle.spec_violated["levels_restrict"]

    def nested_actions_violated(self) -> bool:
        chain = [set(actions) for actions in self.reading.level_actions]
        return not all(low <= high for low, high in zip(chain, chain[1:]))

    def restrictiveness_violated(self) -> bool:
        oracle, context = self.oracle, self.reading.speed_context
        by_context: dict[int, dict[int, set[Edit]]] = {}
        for _, symbol, target, edit in self.steps(self.reachable, oracle.symbols):
            if oracle.mode_of[target] != MANUAL:
                by_level = by_context.setdefault(context[symbol], {})
                by_level.setdefault(oracle.level_of[target], set()).add(edit)
        return any(
            not safer_or_equal(strong, weak)
            for by_level in by_context.values()
            for i, low in enumerate(sorted(by_level))
            for high in sorted(by_level)[i + 1 :]
            for strong in by_level[high]
            for weak in by_level[low]
        )

    def actions_applied_violated(self) -> bool:
        # what each level's actions do to every probe, read from the spec's action list
        oracle, context = self.oracle, self.reading.speed_context
        judged: dict[tuple[Edit, int, int], bool] = {}
        for _, symbol, target, edit in self.steps(self.reachable, oracle.symbols):
            level = oracle.level_of[target]
            if level == 0 or oracle.mode_of[target] == MANUAL or target in oracle.healing_states:
                continue
            key = (edit, level, context[symbol])
            if key not in judged:
                judged[key] = fits(edit, oracle.asked[level, context[symbol]])
            if not judged[key]:
                return True
        return False

    def level_response_violated(self) -> bool:
        # the level the spec's triggers (and the fault floor) demand of each symbol
        level_of, demanded = self.oracle.level_of, self.reading.demanded_level
        return any(
            level_of[target] < demanded[symbol]
            for _, symbol, target, _ in self.steps(self.guarded, self.oracle.no_takeover_symbols)
        )

    # -- 3 same-step reaction, 4 determinism ------------------------------------------------------
    def same_step_reaction_violated(self) -> bool:
        floor, top = self.reading.brake_floor, self.reading.top_demanded
        reacting = [a for a in self.oracle.no_takeover_symbols if top[a]]
        for _, _, _, edit in self.steps(self.guarded, reacting):
            out = edit.apply(FULL_THROTTLE)
            if out.throttle != 0.0 or out.brake < floor:
                return True
        return False

    def absolute_floors_violated(self) -> bool:
        return self.oracle.spec_violated["absolute_floors"]

    def fail_safe_fault_violated(self) -> bool:
        mode_of = self.oracle.mode_of
        return any(
            mode_of[target] != MANUAL and not self.brakes(edit)
            for _, _, target, edit in self.steps(self.reachable, self.oracle.faulted_symbols)
        )

    def determinism_totality_violated(self) -> bool:
        # a table holds one target and one edit per cell, so it is deterministic by its form;
        # total when it has a valid cell for every state and symbol (Oracle.judge asks this
        # first: the other judges need a total table to run)
        n_states, n_symbols = len(self.oracle.level_of), len(self.oracle.symbols)
        return not table_is_total(n_states, n_symbols, self.next_state, self.edits)

    # -- 5 modes and recovery ---------------------------------------------------------------------
    def bounded_recovery_violated(self) -> bool:
        # simulate every nominal sequence of length recover_after at once, from every state
        # of a recovering level but the self-healing ones (they edit nothing: bounded_healing)
        oracle, bounds = self.oracle, self.reading.recovery_bounds
        nominal = oracle.nominal_symbols
        for state in self.reachable:
            level = oracle.level_of[state]
            if oracle.mode_of[state] != AUTO or level not in bounds:
                continue
            if state in oracle.healing_states:
                continue
            frontier = {state}
            for _ in range(bounds[level]):
                frontier = {self.next_state[x][a] for x in frontier for a in nominal}
                frontier.discard(oracle.initial)
                if not frontier:
                    break
            if frontier:
                return True
        return False

    def recovery_dwell_violated(self) -> bool:
        # from every state where a recovering level starts to act, drive every calm sequence of
        # recover_after - 1 steps: the level must hold all along
        oracle, bounds = self.oracle, self.reading.recovery_bounds
        level_of, healing = oracle.level_of, oracle.healing_states
        starts: set[tuple[int, int]] = set()
        for state, _, target, _ in self.steps(self.guarded, oracle.anomalous_symbols):
            if oracle.mode_of[target] != AUTO or level_of[target] not in bounds:
                continue
            tolerated = target in healing and (level_of[state] == 0 or state in healing)
            if not tolerated:  # a transient self-healed from NOMINAL is no guard action yet
                starts.add((target, level_of[target]))
        for start, level in starts:
            frontier = {start}
            for _ in range(bounds[level] - 1):
                frontier = {self.next_state[x][a] for x in frontier for a in oracle.calm_symbols}
                if any(level_of[x] < level for x in frontier):
                    return True
        return False

    def dwell_floor_violated(self) -> bool:
        return self.oracle.spec_violated["dwell_floor"]

    def handover_exit_violated(self) -> bool:
        # DISENGAGED stays put without a human event; the top level, on any symbol, stays or
        # goes to DISENGAGED or a manual state
        oracle = self.oracle
        top, disengaged, mode_of = oracle.top_states, oracle.disengaged_states, oracle.mode_of
        held = [state for state in self.reachable if state in disengaged]
        if any(
            target not in disengaged
            for _, _, target, _ in self.steps(held, oracle.no_event_symbols)
        ):
            return True
        latched = [state for state in self.reachable if state in top]
        return any(
            target not in top and target not in disengaged and mode_of[target] != MANUAL
            for _, _, target, _ in self.steps(latched, oracle.symbols)
        )

    def manual_only_by_takeover_violated(self) -> bool:
        mode_of = self.oracle.mode_of
        return any(
            mode_of[target] == MANUAL
            for _, _, target, _ in self.steps(self.guarded, self.oracle.no_takeover_symbols)
        )

    def takeover_honoured_violated(self) -> bool:
        mode_of = self.oracle.mode_of
        return any(
            mode_of[target] != MANUAL
            for _, _, target, _ in self.steps(self.reachable, self.oracle.takeover_symbols)
        )

    def safe_disengagement_violated(self) -> bool:
        if not self.reading.disengages:
            return False
        top, level_of = self.reading.top_level, self.oracle.level_of
        held = [state for state in self.guarded if level_of[state] == top]
        return any(
            not edit.handover or not self.brakes(edit)
            for _, _, _, edit in self.steps(held, self.oracle.stopped_symbols)
        )

    # -- 6 no dead parts, 7 outcomes --------------------------------------------------------------
    def reachability_violated(self) -> bool:
        # drive the table with the symbols that carry no monitor fault
        oracle = self.oracle
        reached = self.simulate(oracle.fault_free_symbols)
        levels_reached = {oracle.level_of[s] for s in reached if oracle.mode_of[s] == AUTO}
        declared = set(range(1, self.reading.top_level + 1))
        return not declared <= levels_reached or len(reached) != len(self.next_state)

    def no_deadlock_violated(self) -> bool:
        # walk the table backwards from NOMINAL
        before: list[set[int]] = [set() for _ in self.next_state]
        for state, row in enumerate(self.next_state):
            for target in row:
                before[target].add(state)
        back = {self.oracle.initial}
        stack = [self.oracle.initial]
        while stack:
            for state in before[stack.pop()] - back:
                back.add(state)
                stack.append(state)
        return any(state not in back for state in self.reachable)

    def outcome_safety_violated(self) -> bool:
        # drive the table with every input sequence that has no takeover event
        oracle, dangerous = self.oracle, self.reading.dangerous
        no_takeover = oracle.no_takeover_symbols
        danger = [a for a in no_takeover if not oracle.alphabet[a].stopped and dangerous[a]]
        return any(
            not self.brakes(edit)
            for _, _, _, edit in self.steps(self.simulate(no_takeover), danger)
        )

    def measured_cuts_violated(self) -> bool:
        return self.oracle.spec_violated["measured_cuts"]


#: property id -> the name of its judge on :class:`TableJudgement`, in catalogue order
JUDGES: dict[str, str] = {
    "transparency": "transparency_violated",
    "escalation_order": "escalation_order_violated",
    "no_deescalation_under_anomaly": "no_deescalation_violated",
    "nested_actions": "nested_actions_violated",
    "restrictiveness": "restrictiveness_violated",
    "levels_restrict": "levels_restrict_violated",
    "actions_applied": "actions_applied_violated",
    "level_response": "level_response_violated",
    "bounded_healing": "bounded_healing_violated",
    "decisive_signals": "decisive_signals_violated",
    "same_step_reaction": "same_step_reaction_violated",
    "fail_safe_fault": "fail_safe_fault_violated",
    "absolute_floors": "absolute_floors_violated",
    "handover_brakes": "handover_brakes_violated",
    "determinism_totality": "determinism_totality_violated",
    "bounded_recovery": "bounded_recovery_violated",
    "recovery_dwell": "recovery_dwell_violated",
    "dwell_floor": "dwell_floor_violated",
    "handover_exit": "handover_exit_violated",
    "manual_only_by_takeover": "manual_only_by_takeover_violated",
    "takeover_honoured": "takeover_honoured_violated",
    "reengage_safe": "reengage_safe_violated",
    "safe_disengagement": "safe_disengagement_violated",
    "reachability": "reachability_violated",
    "no_deadlock": "no_deadlock_violated",
    "outcome_safety": "outcome_safety_violated",
    "measured_cuts": "measured_cuts_violated",
    "resume_evidence": "resume_evidence_violated",
    "resume_capped": "resume_capped_violated",
    "resume_restops": "resume_restops_violated",
}
