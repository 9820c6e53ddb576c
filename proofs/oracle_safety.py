"""The oracle's judges of the step properties issue 19 added: a decisive signal stops the car
on its own (and every requirement has one that decides it), a hand-over requested while moving
brakes, and MANUAL is left only by a re-engage into at least the level its symbol demands.

Each drives the reachable states of the table on the symbols the property speaks about and
judges the step's edit by what it does to the probe commands (a brake step: every probe comes
out with throttle 0 and at least the emergency floor), the target by its level and mode, and
the symbol by the oracle's own reading of the spec (signal roles, what levels protect).

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> from .oracle import Oracle
>>> automaton = compile_spec(load_spec(shipped_spec_path("deepguard-aware")))
>>> table = automaton.table
>>> edits = [[table.edits[o] for o in row] for row in table.output]
>>> judges = SafetyJudges(Oracle(automaton), table.next_state, edits)
>>> judges.decisive_signals_violated(), judges.reengage_safe_violated()
(False, False)
"""

from __future__ import annotations

from .oracle_table import MANUAL, REENGAGE, TableBase


class SafetyJudges(TableBase):
    """The judges of ``decisive_signals``, ``handover_brakes`` and ``reengage_safe``."""

    def decisive_signals_violated(self) -> bool:
        # a decisive signal alone at its top band: a brake step into a level that protects
        # every requirement the signal decides
        level_of, decided = self.oracle.level_of, self.reading.decided_alone
        protects = self.reading.protects
        if self.oracle.spec_violated["decisive_signals"]:
            return True  # some requirement no decisive signal decides
        alone = [a for a in self.oracle.symbols if decided[a]]
        return any(
            not self.brakes(edit) or not decided[symbol] <= protects[level_of[target]]
            for _, symbol, target, edit in self.steps(self.guarded, alone)
        )

    def handover_brakes_violated(self) -> bool:
        moving = [a for a in self.oracle.symbols if not self.oracle.alphabet[a].stopped]
        return any(
            edit.handover and not self.brakes(edit)
            for _, _, _, edit in self.steps(self.reachable, moving)
        )

    def reengage_safe_violated(self) -> bool:
        oracle, demanded = self.oracle, self.reading.demanded_level
        mode_of, level_of = oracle.mode_of, oracle.level_of
        manual = [state for state in self.reachable if mode_of[state] == MANUAL]
        return any(
            mode_of[target] != MANUAL
            and (oracle.alphabet[symbol].human != REENGAGE or level_of[target] < demanded[symbol])
            for _, symbol, target, _ in self.steps(manual, oracle.symbols)
        )
