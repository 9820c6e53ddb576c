"""Exhaustive checker of the property catalogue (docs/properties.md) over a compiled automaton.

Every property is decided by enumerating the reachable states × the whole input alphabet of
the networkx graph, so a "proved" is a proof for the finite machine — and, since the score is
abstracted to its band by a monotone map, for every real-valued score trace. A violated
property comes with a shortest counterexample: the input trace from NOMINAL to the offending
transition. The catalogue is :data:`~deepguard.proofs.catalogue.CATALOGUE` (reference:
``docs/properties.md``); the report also carries the :mod:`~deepguard.proofs.lints` warnings.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> report = check(compile_spec(load_spec(shipped_spec_path())))
>>> report.holds, len(report.results), report.warnings
(True, 30, ())
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from deepguard.enforcer import Automaton

from . import properties as core
from . import properties_healing as healing
from . import properties_modes as modes
from . import properties_safety as safety
from .catalogue import CATALOGUE, PROPERTY_IDS, Property, describe
from .errors import ProofError
from .lints import CheckWarning, lint
from .machine import Machine, PropertyResult, TraceStep, render_trace
from .properties_resume import DECISIONS as RESUME_DECISIONS
from .properties_spec import DECISIONS as SPEC_DECISIONS

if TYPE_CHECKING:
    import networkx as nx

    from deepguard.specs import GuardSpec

__all__ = [
    "CATALOGUE",
    "PROPERTY_IDS",
    "CheckReport",
    "CheckWarning",
    "Property",
    "PropertyResult",
    "TraceStep",
    "check",
    "render_result",
    "render_trace",
]

#: the machine view the decisions read (kept under its historical name for mutation testing)
_Machine = Machine


@dataclass(frozen=True)
class CheckReport:
    """All property results for one automaton, and the warnings."""

    spec_name: str
    spec_sha256: str
    automaton_sha256: str
    states: int
    symbols: int
    reachable: int
    results: tuple[PropertyResult, ...] = field(default_factory=tuple)
    warnings: tuple[CheckWarning, ...] = field(default_factory=tuple)

    @property
    def holds(self) -> bool:
        """True when every property is proved (warnings do not count)."""
        return all(r.holds for r in self.results)

    @property
    def violated(self) -> tuple[str, ...]:
        """Ids of the violated properties."""
        return tuple(r.id for r in self.results if not r.holds)

    def result(self, property_id: str) -> PropertyResult:
        """The result for ``property_id``."""
        return next(r for r in self.results if r.id == property_id)


_CHECKS: dict[str, Callable[[Machine, Property], PropertyResult]] = {
    "transparency": core.transparency,
    "escalation_order": core.escalation_order,
    "no_deescalation_under_anomaly": core.no_deescalation,
    "nested_actions": core.nested_actions,
    "restrictiveness": core.restrictiveness,
    "levels_restrict": SPEC_DECISIONS["levels_restrict"],
    "actions_applied": core.actions_applied,
    "level_response": core.level_response,
    "bounded_healing": healing.bounded_healing,
    "decisive_signals": safety.decisive_signals,
    "same_step_reaction": core.same_step_reaction,
    "fail_safe_fault": core.fail_safe_fault,
    "absolute_floors": SPEC_DECISIONS["absolute_floors"],
    "handover_brakes": safety.handover_brakes,
    "determinism_totality": core.determinism,
    "bounded_recovery": modes.bounded_recovery,
    "recovery_dwell": modes.recovery_dwell,
    "dwell_floor": SPEC_DECISIONS["dwell_floor"],
    "handover_exit": modes.handover_exit,
    "manual_only_by_takeover": modes.manual_only_by_takeover,
    "takeover_honoured": modes.takeover_honoured,
    "reengage_safe": safety.reengage_safe,
    "safe_disengagement": modes.safe_disengagement,
    "reachability": modes.reachability,
    "no_deadlock": modes.no_deadlock,
    "outcome_safety": modes.outcome_safety,
    "measured_cuts": SPEC_DECISIONS["measured_cuts"],
    **RESUME_DECISIONS,
}
assert tuple(_CHECKS) == PROPERTY_IDS, "every catalogue entry has exactly one decision"


def check(
    automaton: Automaton,
    properties: Iterable[str] | None = None,
    graph: nx.MultiDiGraph | None = None,
) -> CheckReport:
    """Check the catalogue (or the named ``properties``) exhaustively on ``automaton``.

    ``graph`` defaults to ``automaton.graph``; pass another (e.g. a mutated copy) to check it
    against the same spec. An unknown property id raises :class:`~deepguard.proofs.ProofError`.
    """
    wanted = tuple(properties) if properties is not None else PROPERTY_IDS
    unknown = [p for p in wanted if p not in _CHECKS]
    if unknown:
        raise ProofError(f"unknown properties {unknown}; known: {', '.join(PROPERTY_IDS)}")
    machine = Machine(automaton, graph if graph is not None else automaton.graph)
    results = tuple(_CHECKS[p.id](machine, p) for p in CATALOGUE if p.id in wanted)
    return CheckReport(
        spec_name=automaton.spec.name,
        spec_sha256=automaton.spec.sha256(),
        automaton_sha256=automaton.sha256(),
        states=len(machine.succ),
        symbols=machine.n_symbols,
        reachable=len(machine.order),
        results=results,
        warnings=lint(machine),
    )


def render_result(result: PropertyResult, spec: GuardSpec) -> str:
    """``result`` as ``deepguard check`` prints it, a proved property's statement worded in
    ``spec``'s own level and band names (:func:`~deepguard.proofs.catalogue.describe`).

    >>> from deepguard.enforcer import compile_spec
    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> aware = compile_spec(load_spec(shipped_spec_path("deepguard-aware")))
    >>> line = render_result(check(aware, ["handover_exit"]).results[0], aware.spec)
    >>> line.split(") ", 1)[1][:60]
    'DISENGAGED is left only by a human event; stop is left only '
    """
    if not result.holds:
        return result.render()
    worded = result.property._replace(statement=describe(result.property, spec))
    return PropertyResult(worded, True, result.cases).render()


def prove(automaton: Automaton, *, allow_unproved: bool = False) -> Automaton:
    """``automaton`` stamped with the verdict of the whole catalogue (:class:`~deepguard.enforcer.
    ProofStamp`): what the runtime's entry points (``GuardedEnv``, ``deepguard drive``,
    ``serve udacity``, campaigns) require before they run a guard. A violated property raises
    :class:`~deepguard.proofs.ProofError` naming the first one, unless ``allow_unproved``: the
    stamp then records the violations (and the entry points print and audit them).

    >>> from deepguard.enforcer import compile_spec
    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> prove(compile_spec(load_spec(shipped_spec_path()))).proof_status()
    (True, '')
    >>> from pathlib import Path
    >>> broken = compile_spec(load_spec(Path("examples/specs/broken-never-hands-over.yaml")))
    >>> try:
    ...     prove(broken)
    ... except ProofError as err:
    ...     print(str(err).split(" is violated")[0])
    guard 'broken-never-hands-over' is not proved: safe_disengagement
    """
    from dataclasses import replace

    from deepguard.enforcer import ProofStamp

    report = check(automaton)
    first = next((r for r in report.results if not r.holds), None)
    stamp = ProofStamp(
        automaton_sha256=automaton.sha256(),
        proved=first is None,
        violated=report.violated,
        message="" if first is None else first.message,
    )
    if first is not None and not allow_unproved:
        raise ProofError(
            f"guard {automaton.spec.name!r} is not proved: {first.id} is violated "
            f"({first.message}); run `deepguard check` for the trace, or allow it explicitly "
            "(--unproved / allow_unproved=True)"
        )
    return replace(automaton, proof=stamp)
