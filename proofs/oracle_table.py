"""The table under judgement: what the oracle's judges share.

:class:`TableBase` holds one table ``(next_state, edits)`` together with the
:class:`~deepguard.proofs.oracle.Oracle` that read the spec and classified the states (by their
level and mode) and the symbols; it simulates the table forward and applies its edits to the
probe commands of :data:`~deepguard.proofs.oracle_spec.PROBES`. The judges themselves are
methods of its subclasses (:mod:`~deepguard.proofs.oracle_judges`,
:mod:`~deepguard.proofs.oracle_healing`, :mod:`~deepguard.proofs.oracle_safety`).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING, Any

from deepguard.enforcer import Edit

from .oracle_spec import PROBES, Asked

if TYPE_CHECKING:
    from .oracle import Oracle

#: driving modes of a state (its StateInfo.mode)
AUTO, DISENGAGED, MANUAL = "auto", "disengaged", "manual"
#: the human events: one hands the car to the human, the other hands it back
TAKEOVER, REENGAGE = "takeover", "reengage"
#: one step of a table: (state, symbol, target state, edit output)
Step = tuple[int, int, int, Edit]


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


class TableBase:
    """One table under judgement, and what every judge asks of it (the judges are methods of
    the subclasses, :class:`~deepguard.proofs.oracle_judges.TableJudgement`).

    ``reachable`` are the states reachable from NOMINAL on any symbol; ``guarded`` those of them
    where the guard is in charge (automatic or disengaged, not MANUAL).
    """

    def __init__(
        self, oracle: Oracle, next_state: Sequence[Sequence[int]], edits: Sequence[Sequence[Edit]]
    ) -> None:
        self.oracle = oracle
        self.reading = oracle.reading
        self.next_state = next_state
        self.edits = edits
        self.reachable = self.simulate(oracle.symbols)
        self.guarded = [s for s in self.reachable if oracle.mode_of[s] != MANUAL]

    def simulate(self, symbols: Sequence[int]) -> list[int]:
        """Every state the machine can be driven into from NOMINAL with these symbols."""
        initial = self.oracle.initial
        seen = [False] * len(self.next_state)
        seen[initial] = True
        stack = [initial]
        while stack:
            row = self.next_state[stack.pop()]
            for symbol in symbols:
                target = row[symbol]
                if not seen[target]:
                    seen[target] = True
                    stack.append(target)
        return [state for state, reached in enumerate(seen) if reached]

    def brakes(self, edit: Edit) -> bool:
        """Every probe command comes out with throttle 0 and at least the emergency brake."""
        floor = self.reading.brake_floor
        return all(
            out.throttle == 0.0 and out.brake >= floor for out in (edit.apply(p) for p in PROBES)
        )

    def steps(self, states: Sequence[int], symbols: Sequence[int]) -> Iterator[Step]:
        """Every step (state, symbol, target, edit) of ``states`` x ``symbols``."""
        for state in states:
            targets, edits = self.next_state[state], self.edits[state]
            for symbol in symbols:
                yield state, symbol, targets[symbol], edits[symbol]
