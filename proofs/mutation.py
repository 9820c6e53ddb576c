"""Mutation testing of the checker: does it catch every broken automaton?

A *mutant* changes one thing in a compiled automaton: the target state of one transition
(edge mutation) or the edit output on one transition (output mutation). A mutant *breaks a
property* when the independent :mod:`~deepguard.proofs.oracle` says so; it is *killed* when the
checker reports a violation. The mutation score is killed-and-breaking / breaking; a mutant the
checker flags but the oracle accepts is a false alarm. Both must be perfect.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> report = run_mutation_campaign(compile_spec(load_spec(shipped_spec_path())), sample=20)
>>> report.score, report.false_alarms
(1.0, 0)
"""

from __future__ import annotations

import random
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

from deepguard.enforcer import Automaton, Edit

from . import oracle
from .checker import _CHECKS, CATALOGUE, _Machine
from .errors import ProofError


class Mutant(NamedTuple):
    """One single-point change: in ``state`` on symbol ``symbol``, a new target or edit."""

    kind: Literal["edge", "output"]
    state: str
    symbol: int
    target: str
    edit: Edit


@dataclass
class MutationReport:
    """Outcome of a campaign."""

    mutants: int = 0
    breaking: int = 0
    killed: int = 0
    killed_breaking: int = 0
    false_alarms: int = 0
    equivalent: int = 0
    by_kind: Counter[str] = field(default_factory=Counter)
    kills_by_property: Counter[str] = field(default_factory=Counter)
    missed: list[Mutant] = field(default_factory=list)
    false_alarm_examples: list[Mutant] = field(default_factory=list)
    oracle_not_judged: dict[str, str] = field(default_factory=dict)

    @property
    def score(self) -> float:
        """Share of property-breaking mutants that the checker caught (1.0 when none broke)."""
        return self.killed_breaking / self.breaking if self.breaking else 1.0

    def summary(self) -> str:
        """Multi-line text summary."""
        lines = [
            f"mutants: {self.mutants} ({dict(self.by_kind)})",
            f"breaking a property (oracle): {self.breaking}; equivalent: {self.equivalent}",
            "properties the oracle does not judge: "
            + (", ".join(f"{k} ({v})" for k, v in self.oracle_not_judged.items()) or "none"),
            f"killed by the checker: {self.killed}; of the breaking ones: {self.killed_breaking}",
            f"mutation score: {self.score:.4f}; false alarms: {self.false_alarms}",
            "first property violated per killed mutant: "
            + ", ".join(f"{k} {v}" for k, v in self.kills_by_property.most_common()),
        ]
        return "\n".join(lines)


def enumerate_mutants(automaton: Automaton) -> Iterator[Mutant]:
    """Every single-edge and single-output mutant of ``automaton``, in a fixed order."""
    table = automaton.table
    names = [s.name for s in automaton.states]
    edits = table.edits
    for s, name in enumerate(names):
        for sym in range(len(automaton.alphabet)):
            target = names[table.next_state[s][sym]]
            edit = edits[table.output[s][sym]]
            for other in names:
                if other != target:
                    yield Mutant("edge", name, sym, other, edit)
            for other_edit in edits:
                if other_edit != edit:
                    yield Mutant("output", name, sym, target, other_edit)


def run_mutation_campaign(
    automaton: Automaton,
    *,
    sample: int | None = None,
    seed: int = 0,
    progress: bool = False,
) -> MutationReport:
    """Mutate ``automaton`` one point at a time and score the checker against the oracle.

    ``sample`` draws that many mutants at random (seeded) instead of all of them; it must be
    a positive integer (:class:`~deepguard.proofs.ProofError` otherwise). ``progress`` shows a
    tqdm bar when tqdm is installed (it is an optional dependency: no bar without it).
    """
    if sample is not None and (
        isinstance(sample, bool) or not isinstance(sample, int) or sample < 1
    ):
        raise ProofError(f"the mutant sample must be a positive integer, got {sample!r}")
    mutants = list(enumerate_mutants(automaton))
    if sample is not None and sample < len(mutants):
        mutants = random.Random(seed).sample(mutants, sample)
    machine = _Machine(automaton, automaton.graph)
    table = automaton.table
    index = {s.name: i for i, s in enumerate(automaton.states)}
    base_next = [list(row) for row in table.next_state]
    base_edits = [[table.edits[o] for o in row] for row in table.output]
    judge = oracle.Oracle(automaton)
    report = MutationReport(oracle_not_judged=dict(oracle.NOT_JUDGED))
    iterator = _with_progress(mutants) if progress else mutants
    for mutant in iterator:
        s, sym = index[mutant.state], mutant.symbol
        saved_succ = machine.succ[mutant.state][sym]
        saved_next, saved_edit = base_next[s][sym], base_edits[s][sym]
        machine.succ[mutant.state][sym] = [(mutant.target, mutant.edit)]
        base_next[s][sym] = index[mutant.target]
        base_edits[s][sym] = mutant.edit
        machine.refresh()
        killed_by = next((p.id for p in CATALOGUE if not _CHECKS[p.id](machine, p).holds), None)
        breaks = bool(judge.violations(base_next, base_edits, first_only=True))
        machine.succ[mutant.state][sym] = saved_succ
        base_next[s][sym], base_edits[s][sym] = saved_next, saved_edit
        report.mutants += 1
        report.by_kind[mutant.kind] += 1
        report.breaking += breaks
        report.equivalent += not breaks
        if killed_by is not None:
            report.killed += 1
            report.kills_by_property[killed_by] += 1
            if breaks:
                report.killed_breaking += 1
            else:
                report.false_alarms += 1
                report.false_alarm_examples.append(mutant)
        elif breaks:
            report.missed.append(mutant)
    machine.refresh()
    return report


def judge_mutant(automaton: Automaton, mutant: Mutant) -> tuple[frozenset[str], frozenset[str]]:
    """Every property the checker and every property the oracle find violated on one mutant
    (all of them, where a campaign stops at the first): the two sets agree when both are right.

    >>> from deepguard.enforcer import compile_spec
    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> automaton = compile_spec(load_spec(shipped_spec_path()))
    >>> checker, by_oracle = judge_mutant(automaton, Mutant("edge", "L3", 0, "NOMINAL", Edit()))
    >>> checker == by_oracle, sorted(checker)
    (True, ['handover_exit', 'safe_disengagement'])
    """
    machine = _Machine(automaton, automaton.graph)
    machine.succ[mutant.state][mutant.symbol] = [(mutant.target, mutant.edit)]
    machine.refresh()
    found = frozenset(p.id for p in CATALOGUE if not _CHECKS[p.id](machine, p).holds)
    table = automaton.table
    index = {s.name: i for i, s in enumerate(automaton.states)}
    next_state = [list(row) for row in table.next_state]
    edits = [[table.edits[o] for o in row] for row in table.output]
    s = index[mutant.state]
    next_state[s][mutant.symbol] = index[mutant.target]
    edits[s][mutant.symbol] = mutant.edit
    return found, frozenset(oracle.Oracle(automaton).violations(next_state, edits))


def _with_progress(mutants: list[Mutant]) -> Iterable[Mutant]:
    """``mutants`` behind a tqdm bar, or as they are when tqdm is not installed."""
    try:
        from tqdm import tqdm
    except ImportError:
        return mutants
    return tqdm(mutants, desc="mutants", unit="mutant")
