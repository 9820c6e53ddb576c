"""A second, independent decision procedure for the property catalogue.

Where :mod:`deepguard.proofs.checker` reads the networkx graph and the checker's per-symbol
facts, this oracle reads the flat runtime table (what the :class:`~deepguard.enforcer.Enforcer`
executes) and the spec itself (:mod:`~deepguard.proofs.oracle_reading`: signals, their cuts
and roles, the triggers as written, levels and what they protect, actions, speed cuts, the
fault level, timing), simulates the table forward and judges edits by their effect on probe
commands rather than by comparing their fields (:mod:`~deepguard.proofs.oracle_judges`); the
properties of the spec itself it decides once, from the spec
(:mod:`~deepguard.proofs.oracle_spec`). It exists to validate the checker: mutation
testing counts a mutant as *breaking a property* when this oracle says so, and the checker must
catch every such mutant (and flag no other). It judges every property of the catalogue;
:data:`NOT_JUDGED` names, with the reason, any it leaves out (none).

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> automaton = compile_spec(load_spec(shipped_spec_path()))
>>> table = automaton.table
>>> edits = [[table.edits[o] for o in row] for row in table.output]
>>> violations(automaton, table.next_state, edits)
set()
>>> report = Oracle(automaton).judge(table.next_state, edits)
>>> len(report.judged), report.not_judged
(30, {})
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from deepguard.enforcer import Automaton, Edit

from .catalogue import PROPERTY_IDS
from .oracle_judges import (
    AUTO,
    DISENGAGED,
    JUDGES,
    PROBES,
    TAKEOVER,
    TableJudgement,
    table_is_total,
)
from .oracle_reading import NO_HUMAN_EVENT, SpecReading, read_guard_spec
from .oracle_spec import spec_violations

__all__ = ["NOT_JUDGED", "PROBES", "Oracle", "OracleReport", "read_spec", "violations"]

Table = Sequence[Sequence[int]]
EditTable = Sequence[Sequence[Edit]]
TOTALITY = "determinism_totality"
#: catalogue properties the oracle has no judge for, with the reason (none: it judges all)
NOT_JUDGED: dict[str, str] = {
    p: "the oracle has no judge for it" for p in PROPERTY_IDS if p not in JUDGES
}


@dataclass(frozen=True)
class OracleReport:
    """The oracle's verdict on one table: the properties it judged, those it found violated,
    and those it did not judge (property id -> why)."""

    judged: tuple[str, ...]
    violated: frozenset[str]
    not_judged: dict[str, str] = field(default_factory=dict)


def violations(
    automaton: Automaton,
    next_state: Table,
    edits: EditTable,
    *,
    first_only: bool = False,
) -> set[str]:
    """Ids of the properties that the table ``(next_state, edits)`` violates.

    ``next_state[s][a]`` is the index of the state reached from state ``s`` on symbol ``a``;
    ``edits[s][a]`` the edit output on that step. With ``first_only`` the search stops at the
    first violation found (enough to know that a mutant breaks something).

    >>> from pathlib import Path
    >>> from deepguard.enforcer import compile_spec
    >>> from deepguard.specs import load_spec
    >>> a = compile_spec(load_spec(Path("examples/specs/broken-ignores-takeover.yaml")))
    >>> t = a.table
    >>> violations(a, t.next_state, [[t.edits[o] for o in row] for row in t.output])
    {'takeover_honoured'}
    """
    return Oracle(automaton).violations(next_state, edits, first_only=first_only)


def read_spec(automaton: Automaton) -> SpecReading:
    """The automaton's spec, read by the oracle's own reader (v1 specs load into the one model).

    >>> from deepguard.enforcer import compile_spec
    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> read_spec(compile_spec(load_spec(shipped_spec_path()))).top_level
    3
    """
    return read_guard_spec(automaton)


class Oracle:
    """The oracle for one automaton's states, alphabet and spec (tables may vary: mutants).

    States are told apart by their level and mode (``StateInfo``) and the spec's level
    structure; symbols by the spec reading and their own fields (fault, stopped, human event).
    """

    def __init__(self, automaton: Automaton) -> None:
        self.automaton = automaton
        self.reading = reading = read_spec(automaton)
        self.alphabet = alphabet = automaton.alphabet
        states = automaton.states
        self.level_of = [s.level for s in states]
        self.mode_of = [s.mode for s in states]
        self.initial = automaton.state_index(automaton.initial)
        self.healing_states = frozenset(
            i for i, s in enumerate(states) if s.name in reading.healing_states
        )
        top = reading.top_level
        self.top_states = {i for i, s in enumerate(states) if s.level == top and s.mode == AUTO}
        self.disengaged_states = {i for i, s in enumerate(states) if s.mode == DISENGAGED}
        self.symbols = range(len(alphabet))
        self._classify_symbols()
        #: the verdicts on the properties of the spec itself (no table changes them)
        self.spec_violated = spec_violations(automaton.spec, reading.recovery_bounds)
        self.asked = {
            (n, context): tuple(reading.asks(n, context, probe) for probe in PROBES)
            for n in range(1, top + 1)
            for context in set(reading.speed_context)
        }

    def _classify_symbols(self) -> None:
        """The symbol lists the judges quantify over (by the reading and the symbols' own
        fault, stopped and human-event fields)."""
        reading, alphabet, symbols = self.reading, self.alphabet, self.symbols
        human = [s.human for s in alphabet]
        faulted = [bool(s.fault) for s in alphabet]
        self.nominal_symbols = [a for a in symbols if reading.nominal[a]]
        self.no_event_symbols = [a for a in symbols if human[a] == NO_HUMAN_EVENT]
        self.no_takeover_symbols = [a for a in symbols if human[a] != TAKEOVER]
        self.takeover_symbols = [a for a in symbols if human[a] == TAKEOVER]
        self.faulted_symbols = [a for a in symbols if faulted[a]]
        self.fault_free_symbols = [a for a in symbols if not faulted[a]]
        self.anomalous_symbols = [a for a in self.no_takeover_symbols if reading.anomalous[a]]
        self.calm_symbols = [
            a for a in self.no_takeover_symbols if not reading.anomalous[a] and not faulted[a]
        ]
        #: stopped, no human event
        self.stopped_symbols = [a for a in self.no_event_symbols if alphabet[a].stopped]

    def judge(
        self, next_state: Table, edits: EditTable, *, first_only: bool = False
    ) -> OracleReport:
        """Judge every property of the catalogue on the table (see :func:`violations`). A table
        that is not total violates ``determinism_totality``; no other property is judged on
        it (no run of it is defined)."""
        if not table_is_total(len(self.level_of), len(self.alphabet), next_state, edits):
            why = "the table is not total, so no run of it is defined"
            skipped = {p: why for p in PROPERTY_IDS if p != TOTALITY}
            return OracleReport((TOTALITY,), frozenset({TOTALITY}), skipped)
        judgement = TableJudgement(self, next_state, edits)
        judged: list[str] = []
        found: set[str] = set()
        for prop, violated in judgement.judges():
            judged.append(prop)
            if violated():
                found.add(prop)
                if first_only:
                    break
        return OracleReport(tuple(judged), frozenset(found), dict(NOT_JUDGED))

    def violations(
        self, next_state: Table, edits: EditTable, *, first_only: bool = False
    ) -> set[str]:
        """See :func:`violations`."""
        return set(self.judge(next_state, edits, first_only=first_only).violated)
