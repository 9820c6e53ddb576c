"""The highway campaign's tables from its recorded runs, through the CarRacing testbed's own
table functions (:mod:`deepguard.testbed.tables`: the window protocol, survival-aware
prediction, survivors, Table 5) and the highway's collision count per run.

Runs are :class:`deepguard.testbed.runs.RecordedRun` with an
:class:`~.anomalies.AnomalySpec` as their setting (the shared functions read only its
``label``) and the seed as their track.

>>> from deepguard.testbed.runs import RecordedRun
>>> from .anomalies import AnomalySpec
>>> runs = [RecordedRun(AnomalySpec(kind="fog"), 1000, "a"), RecordedRun(None, 1000, "n")]
>>> crash = {"collision": np.array([0, 1]), "misbehaviour": np.array([0, 1])}
>>> calm = {"collision": np.array([0, 0]), "misbehaviour": np.array([0, 0])}
>>> stops = {"a": np.array([False, False]), "n": np.array([False, False])}
>>> row, = collision_rows("g", "cnn", runs, {"a": crash, "n": calm},
...                       {"a": calm, "n": calm}, stops)[:1]
>>> row.unguarded_collision_runs, row.prevented_runs, row.prevented_pct
(1, 1, 100.0)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from deepguard.testbed.runs import RecordedRun

from .results import PLACEHOLDER_ADS, CollisionRow, as_highway

__all__ = ["collision_rows", "prevention_tables", "survival_for", "table4_for"]

Log = Mapping[str, np.ndarray]


def _any(log: Log, column: str) -> bool:
    return bool(np.any(np.asarray(log[column], int)))


def collision_rows(
    spec: str,
    ads: str,
    runs: Sequence[RecordedRun],
    unguarded: Mapping[str, Log],
    guarded: Mapping[str, Log],
    stops: Mapping[str, np.ndarray],
) -> list[CollisionRow]:
    """Per anomaly (``all`` first): runs that collided unguarded / guarded, those the guard
    spared, new ones, and the needless stops of the runs the ADS survives (no misbehaviour
    unguarded; ``stops``: per run, the guard-stop flags of its guarded run)."""
    anomalous = [r for r in runs if r.setting]
    groups = {"all": anomalous}
    for label in dict.fromkeys(r.setting.label for r in anomalous):
        groups[label] = [r for r in anomalous if r.setting.label == label]
    rows = []
    for anomaly, chosen in groups.items():
        u = [_any(unguarded[r.key], "collision") for r in chosen]
        g = [_any(guarded[r.key], "collision") for r in chosen]
        survivors = [r for r in chosen if not _any(unguarded[r.key], "misbehaviour")]
        stopped = sum(bool(np.any(stops[r.key])) for r in survivors)
        prevented = sum(a and not b for a, b in zip(u, g))
        rows.append(
            CollisionRow(
                spec=spec,
                ads=ads,
                anomaly=anomaly,
                runs=len(chosen),
                unguarded_collision_runs=sum(u),
                guarded_collision_runs=sum(g),
                prevented_runs=prevented,
                new_collision_runs=sum(b and not a for a, b in zip(u, g)),
                prevented_pct=100.0 * prevented / sum(u) if sum(u) else None,
                survivors=len(survivors),
                needless_stop_runs=stopped,
                needless_stop_pct=100.0 * stopped / len(survivors) if survivors else None,
            )
        )
    return rows


def table4_for(
    approach: str,
    ads: str,
    detector: str,
    scored: Any,
    threshold: float,
    protocol: Any,
) -> tuple[Any, list[Any]]:
    """Table 4's row and TTM curve of one approach
    (:func:`deepguard.testbed.tables.prediction_rows`)."""
    from deepguard.testbed.tables import prediction_rows

    row, curve = prediction_rows(approach, PLACEHOLDER_ADS, detector, scored, threshold, protocol)
    return as_highway(row, ads), [as_highway(c, ads) for c in curve]


def survival_for(
    approach: str, ads: str, detector: str, scored: Any, threshold: float, protocol: Any
) -> list[Any]:
    """Survival-aware rows of one approach (:func:`deepguard.testbed.tables.survival_rows`)."""
    from deepguard.testbed.tables import survival_rows

    rows = survival_rows(approach, PLACEHOLDER_ADS, detector, scored, threshold, protocol)
    return [as_highway(r, ads) for r in rows]


def prevention_tables(
    cfg: Any,
    ads: str,
    plan: Any,
    runs: Sequence[RecordedRun],
    unguarded: Mapping[str, Log],
    guarded: Mapping[str, Log],
    predicted: Mapping[str, bool],
    near_miss: float,
    *,
    column: str = "misbehaviour",
    detector: str = "",
) -> list[Any]:
    """Table 5 of one guard (:func:`deepguard.testbed.tables.prevention_rows_per_anomaly`),
    ``all`` then per anomaly, with ``column`` as the misbehaviour (``collision``: SR2 only)."""
    from deepguard.testbed.tables import (
        PreventionCriteria,
        PreventionRuns,
        prevention_rows_per_anomaly,
    )

    def view(log: Log) -> dict[str, np.ndarray]:
        return {**log, "misbehaviour": np.asarray(log[column], int)}

    anomalous = [r for r in runs if r.setting]
    nominal = [r for r in runs if not r.setting]
    prevention = PreventionRuns(
        unguarded=[view(unguarded[r.key]) for r in anomalous],
        guarded=[view(guarded[r.key]) for r in anomalous],
        predicted=[predicted[r.key] for r in anomalous],
        nominal_guarded=[view(guarded[r.key]) for r in nominal],
    )
    criteria = PreventionCriteria(
        spec=plan.name,
        recover_after=plan.recover_after,
        near_miss_cte=near_miss,
        stop_speed=float(plan.spec.vehicle.stop_speed),
        latched_states=plan.latched_states,
    )
    labels = [r.setting.label for r in anomalous]
    rows = prevention_rows_per_anomaly(
        cfg, PLACEHOLDER_ADS, detector, prevention, criteria, labels=labels
    )
    return [as_highway(r, ads) for r in rows]
