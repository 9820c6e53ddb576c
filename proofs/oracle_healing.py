"""The oracle's judge of ``bounded_healing``: self-healing episodes stay short, also when the
anomaly comes and goes.

An *episode* starts on a step (no takeover) into one of the self-healing states the spec's
first level declares (the oracle's own reading of their names) from a state outside them, which
must be NOMINAL, and lasts while the steps (no takeover) stay among them. The judge drives every
episode forward through the table, keeping per self-healing state the most anomalous steps an
episode can have answered with self-healing when it gets there, and the fewest calm steps since
its last anomalous step (or its start): the first must stay within ``warning_after``, the
second must reach the forget window before a calm step, or a fault that demands nothing, leaves
for a level-0 state. A step whose symbol forbids self-healing (``heal_unless``) never ends in
it.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> from .oracle import Oracle
>>> automaton = compile_spec(load_spec(shipped_spec_path()))
>>> table = automaton.table
>>> edits = [[table.edits[o] for o in row] for row in table.output]
>>> HealingJudges(Oracle(automaton), table.next_state, edits).bounded_healing_violated()
False
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence

from .oracle_table import MANUAL, TableBase

#: a start of an episode: (its symbol, the self-healing state it enters)
Entry = tuple[int, int]


class HealingJudges(TableBase):
    """The judge of ``bounded_healing`` (see the module docstring)."""

    def bounded_healing_violated(self) -> bool:
        oracle, forbidden = self.oracle, self.reading.heal_forbidden
        healing = oracle.healing_states
        for _, symbol, target, _ in self.steps(self.guarded, oracle.anomalous_symbols):
            if target in healing and forbidden[symbol]:
                return True
        outside = [state for state in self.reachable if state not in healing]
        starts = [
            (state, symbol, target)
            for state, symbol, target, _ in self.steps(outside, oracle.no_takeover_symbols)
            if target in healing
        ]
        if any(state != oracle.initial for state, _, _ in starts):
            return True  # once a level acts, or the human drives, the guard never heals again
        entries = [(symbol, target) for _, symbol, target in starts]
        return self._tolerates_too_many(entries) or self._forgets_too_soon(entries)

    def _drive(
        self,
        entries: Sequence[Entry],
        start: Callable[[int], int],
        step: Callable[[int, int], int],
        cap: int,
    ) -> dict[int, int] | None:
        """Drive every episode from ``entries`` through the self-healing states: per state the
        largest value an episode can carry there (``start(symbol)`` on entry, ``step(value,
        symbol)`` on each step within them). ``None`` when some value exceeds ``cap``."""
        healing, symbols = self.oracle.healing_states, self.oracle.no_takeover_symbols
        best: dict[int, int] = {}
        pending: deque[int] = deque()

        def offer(state: int, value: int) -> bool:
            if value > cap:
                return False
            if value > best.get(state, -1):
                best[state] = value
                pending.append(state)
            return True

        for symbol, target in entries:
            if not offer(target, start(symbol)):
                return None
        while pending:
            state = pending.popleft()
            value, row = best[state], self.next_state[state]
            for symbol in symbols:
                if row[symbol] in healing and not offer(row[symbol], step(value, symbol)):
                    return None
        return best

    def _tolerates_too_many(self, entries: Sequence[Entry]) -> bool:
        """Some episode answers more than ``warning_after`` anomalous steps with self-healing."""
        anomalous = self.reading.anomalous
        driven = self._drive(
            entries,
            lambda symbol: int(anomalous[symbol]),
            lambda count, symbol: count + anomalous[symbol],
            self.reading.heal_bound,
        )
        return driven is None

    def _forgets_too_soon(self, entries: Sequence[Entry]) -> bool:
        """Some episode leaves self-healing for a level-0 state on a calm step, or a fault that
        demands nothing, before the forget window of consecutive calm steps has passed."""
        oracle, forget = self.oracle, self.reading.heal_forget
        calm = set(oracle.calm_symbols)
        quiet = [a for a in oracle.no_takeover_symbols if not self.reading.anomalous[a]]

        def after(left: int, symbol: int) -> int:
            if self.reading.anomalous[symbol]:
                return forget
            return max(left - (symbol in calm), 0)

        # an episode carries the calm steps it still lacks: the most of them is the worst case
        left = self._drive(entries, lambda symbol: after(forget, symbol), after, forget) or {}
        for state, remaining in left.items():
            targets = self.next_state[state]
            for symbol in quiet:
                target = targets[symbol]
                if target in oracle.healing_states or oracle.level_of[target] != 0:
                    continue
                if oracle.mode_of[target] != MANUAL and remaining - (symbol in calm) > 0:
                    return True
        return False
