"""A guard's trade-off as a frontier: the same guard driven in the closed loop at several
operating points, each reported as prevented % vs needless stops % vs autonomous distance.

An *operating point* ``k`` of a guard is its spec with every false-alarm-rate cut multiplied
by ``k`` (``k > 1``: more false alarms allowed, the guard acts earlier; ``k < 1``: later).
Cut points on the ``error`` scale are absolute scores and stay as written. The automaton does
not depend on where the cuts lie, so every point runs the guard's own proved automaton (its
proof is checked again by :func:`~.guards.proved_automaton`, which recompiles the scaled spec
and reuses the stamp only for the identical automaton). The points are chosen before any run
(:class:`~.config.FrontierConfig`): no anomaly picks them.

>>> from deepguard.testbed.guards import load_guard
>>> plan = operating_point(load_guard("deepguard-aware"), 2.0)
>>> plan.name, plan.spec.signals["cte"].cuts
('deepguard-aware@x2', {'B1': 0.02, 'B2': 0.006, 'B3': 0.002})
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

from .errors import TestbedError
from .guards import GuardPlan, proved_automaton
from .results import FrontierRow

#: Cuts scaled past this false-alarm rate are refused: a "cut" that fires on half the
#: nominal steps is no cut.
MAX_SCALED_FAR = 0.5


def point_name(guard: str, point: float) -> str:
    """The name of ``guard`` at operating point ``point`` (its cells' folder).

    >>> point_name("deepguard-aware", 0.25)
    'deepguard-aware@x0.25'
    """
    return f"{guard}@x{point:g}"


def scaled_signal(signal: Any, point: float, where: str) -> Any:
    """``signal`` with its false-alarm-rate cuts multiplied by ``point`` (an ``error``-scale
    signal unchanged); :class:`TestbedError` when a scaled rate leaves (0, ``MAX_SCALED_FAR``].

    >>> from deepguard.specs.core import Signal
    >>> scaled_signal(Signal(scale="far", cuts={"B1": 0.05, "B2": 0.01}), 0.5, "g").cuts
    {'B1': 0.025, 'B2': 0.005}
    """
    if signal.scale != "far":
        return signal
    cuts = {band: float(value) * point for band, value in signal.cuts.items()}
    wrong = {b: c for b, c in cuts.items() if not (0 < c <= MAX_SCALED_FAR and math.isfinite(c))}
    if wrong:
        raise TestbedError(
            f"{where}: point {point:g} scales cut(s) {wrong} past a false-alarm rate of "
            f"{MAX_SCALED_FAR}: choose a smaller point"
        )
    return signal.model_copy(update={"cuts": cuts})


def operating_point(plan: GuardPlan, point: float) -> GuardPlan:
    """``plan`` at operating point ``point``: its spec's FAR cuts scaled, the same automaton
    (re-proved: compiled from the scaled spec and checked to be the proved one), named
    :func:`point_name` (:class:`TestbedError` for a guard without a FAR cut)."""
    name = point_name(plan.name, point)
    spec = plan.spec
    if not any(s.scale == "far" for s in spec.signals.values()):
        raise TestbedError(
            f"guard {plan.name!r} has no false-alarm-rate cut to scale: its frontier is one "
            "point (leave it out of frontier.guards)"
        )
    signals = {n: scaled_signal(s, point, name) for n, s in spec.signals.items()}
    scaled = spec.model_copy(update={"signals": signals})
    automaton = proved_automaton(scaled, allow_unproved=bool(plan.unproved))
    if automaton.sha256() != plan.automaton.sha256():  # cut values never reach the automaton
        raise TestbedError(f"{name}: scaling the cuts changed the automaton")
    return replace(plan, name=name, spec=scaled, automaton=automaton)


@dataclass(frozen=True)
class OperatingPoint:
    """One point of a guard's frontier: the ``guard`` (its plan name), the ``point`` and the
    plan driven there (the guard's own plan at point 1)."""

    guard: str
    point: float
    plan: GuardPlan


def frontier_points(cfg: Any, guards: Mapping[str, GuardPlan]) -> dict[str, OperatingPoint]:
    """Every operating point the campaign drives besides its guards, by plan name (empty
    without ``cfg.frontier``); :class:`TestbedError` for a frontier guard that is not one of
    the campaign's.

    >>> from deepguard.testbed.config import FrontierConfig, quick_demo_config
    >>> from deepguard.testbed.guards import load_guards
    >>> cfg = quick_demo_config().model_copy(update={"frontier": FrontierConfig(points=(0.5,))})
    >>> list(frontier_points(cfg, load_guards(cfg.guard_refs)))
    ['deepguard-calibrated@x0.5', 'deepguard-aware@x0.5']
    """
    if cfg.frontier is None:
        return {}
    chosen = cfg.frontier.guards if cfg.frontier.guards is not None else tuple(guards)
    unknown = [g for g in chosen if g not in guards]
    if unknown:
        raise TestbedError(
            f"frontier.guards {unknown} are not guards of the campaign ({', '.join(guards)})"
        )
    points: dict[str, OperatingPoint] = {}
    for guard in chosen:
        for point in cfg.frontier.points:
            plan = operating_point(guards[guard], point)
            if plan.name in guards:
                raise TestbedError(f"operating point {plan.name!r} is also a campaign guard")
            points[plan.name] = OperatingPoint(guard, point, plan)
    return points


def frontier_runs(cfg: Any) -> list[tuple[Any, int]]:
    """(anomaly or None, track) of every run an operating point drives: the campaign's runs
    on ``frontier.tracks`` (default: all of them).

    >>> from deepguard.testbed.config import FrontierConfig, demo_config
    >>> cfg = demo_config().model_copy(update={"frontier": FrontierConfig(tracks=(1000,))})
    >>> len(frontier_runs(cfg)), len(cfg.runs)
    (9, 27)
    """
    tracks = cfg.frontier.tracks if cfg.frontier is not None else None
    return [(s, t) for s, t in cfg.runs if tracks is None or t in tracks]


def frontier_row(guard: str, point: float, row: Any) -> FrontierRow:
    """The frontier row of ``guard`` at ``point`` from its Table 5 row (``anomaly="all"``)
    over the frontier's runs."""
    shared = set(FrontierRow.model_fields) - {"spec", "point"}
    return FrontierRow(spec=guard, point=point, **row.model_dump(include=shared))


def frontier_curves(
    rows: Sequence[FrontierRow],
) -> dict[tuple[str, str, str], list[FrontierRow]]:
    """The rows by (ADS, detector, guard), each curve ordered by point.

    >>> row = dict(ads="dave2", detector="vae", misbehaviours=2, survivors=1, prevented_pct=1.0,
    ...            prevented_of_all_pct=1.0, needless_stop_pct=0.0, autonomous_distance_share=1.0,
    ...            nominal_edits_per_km=0.0, edits_without_cause=0)
    >>> rows = [FrontierRow(spec="g", point=p, **row) for p in (2.0, 0.5, 1.0)]
    >>> [r.point for r in frontier_curves(rows)[("dave2", "vae", "g")]]
    [0.5, 1.0, 2.0]
    """
    curves: dict[tuple[str, str, str], list[FrontierRow]] = {}
    for row in rows:
        curves.setdefault((row.ads, row.detector, row.spec), []).append(row)
    return {key: sorted(curve, key=lambda r: r.point) for key, curve in curves.items()}
