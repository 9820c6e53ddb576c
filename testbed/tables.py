"""The campaign's tables from recorded runs: Table 4 (prediction, window protocol) with its
time-to-misbehaviour curve, the survival-aware prediction rows (the anomalous runs the ADS
survives give negatives too) and the survivor rule, Table 5 (prevention, paired
unguarded/guarded runs; :mod:`.prevention`), DeepGuard's score by run outcome, and the check
that no command was edited without cause.

Scores and misbehaviour flags are per-frame arrays by cell key; logs are the columns of a run
log (:func:`deepguard.testbed.recording.read_run`).

>>> log = {"state": np.array(["NOMINAL", "L1.r0"]), "band": np.array(["N", "B1"]),
...        "intervened": np.array([0, 1]), "mode": np.array(["auto", "auto"])}
>>> edits_without_cause(log, recover_after=25)
0
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .metrics import (
    PredictionMetrics,
    RunTrace,
    WindowProtocol,
    evaluate,
    frame_metrics,
    ttm_curve,
)
from .prevention import (
    Log,
    PreventionCriteria,
    PreventionRuns,
    edits_without_cause,
    guard_stops,
    prevention_row,
    prevention_rows_per_anomaly,
)
from .results import Approach, OutcomeRow, PredictionRow, SurvivalRow, SurvivorRow, TTMRow
from .runs import RecordedRun

__all__ = [
    "Log",
    "PreventionCriteria",
    "PreventionRuns",
    "ScoredRuns",
    "edits_without_cause",
    "guard_stops",
    "prediction_rows",
    "prevention_row",
    "prevention_rows_per_anomaly",
    "score_by_outcome",
    "survival_rows",
    "survivor_rows",
]


@dataclass(frozen=True)
class ScoredRuns:
    """Recorded ``runs`` with one approach's per-frame ``scores`` and the runs' misbehaviour
    ``flags`` (both by cell key).

    >>> runs = [RecordedRun(None, 1, "n")]
    >>> scored = ScoredRuns(runs, {"n": np.zeros(3)}, {"n": np.zeros(3, bool)})
    >>> scored.traces(runs)[0].scores.tolist()
    [0.0, 0.0, 0.0]
    """

    runs: Sequence[RecordedRun]
    scores: Mapping[str, np.ndarray]
    flags: Mapping[str, np.ndarray]

    def traces(self, chosen: Iterable[RecordedRun]) -> list[RunTrace]:
        """The score and misbehaviour trace of each of the ``chosen`` runs."""
        return [RunTrace(self.scores[r.key], self.flags[r.key]) for r in chosen]


def prediction_rows(
    approach: Approach,
    ads: str,
    detector: str,
    scored: ScoredRuns,
    threshold: float,
    protocol: WindowProtocol,
) -> tuple[PredictionRow, list[TTMRow]]:
    """Table 4's row and the TTM curve of one approach whose per-frame scores (``scored``)
    are compared with ``threshold``; anomalous runs give the positives, nominal ones the
    negatives.

    >>> from deepguard.testbed.config import AnomalySetting
    >>> runs = [RecordedRun(AnomalySetting(kind="fog"), 1, "a"), RecordedRun(None, 1, "n")]
    >>> crash = np.zeros(40, bool); crash[30] = True
    >>> scored = ScoredRuns(runs, {"a": np.full(40, 0.9), "n": np.zeros(40)},
    ...                     {"a": crash, "n": np.zeros(40, bool)})
    >>> p = WindowProtocol(fps=10, reaction_seconds=0.5, anomaly_seconds=1, normal_seconds=1)
    >>> row, curve = prediction_rows("DeepGuard", "dave2", "vae", scored, 0.5, p)
    >>> row.tp, row.fp
    (1, 0)
    """
    anomalous = scored.traces(r for r in scored.runs if r.setting)
    nominal = scored.traces(r for r in scored.runs if not r.setting)
    windows = evaluate(anomalous, nominal, threshold, protocol)
    frames = frame_metrics(anomalous, nominal, threshold, protocol)
    who = {"approach": approach, "ads": ads, "detector": detector}
    row = PredictionRow(
        **who, threshold=threshold, **windows.as_row(), auc_prc_frames=frames.auc_prc
    )
    curve = [TTMRow(**who, **point) for point in ttm_curve(anomalous, nominal, threshold, protocol)]
    return row, curve


def score_by_outcome(
    ads: str,
    detector: str,
    runs: Sequence[RecordedRun],
    scores: Mapping[str, np.ndarray],
    flags: Mapping[str, np.ndarray],
    cuts: tuple[float, ...],
) -> list[OutcomeRow]:
    """Per anomaly setting: how high DeepGuard's score got in the unguarded runs the ADS
    survived versus, in the runs where it misbehaved, before the first misbehaviour (a run
    that misbehaves in its first frame counts as misbehaved but has no score before it).

    This is what decides whether graded levels can spare the survivors: a guard can only let a
    car drive on through an anomaly the ADS copes with if such runs score below the runs that
    end in a misbehaviour.

    >>> from deepguard.testbed.config import AnomalySetting
    >>> s = AnomalySetting(kind="fog")
    >>> runs = [RecordedRun(s, 1, "a"), RecordedRun(s, 2, "b"), RecordedRun(None, 3, "c")]
    >>> scores = {"a": np.array([0.1, 0.5, 0.2]), "b": np.array([0.1, 0.9, 0.3]),
    ...           "c": np.zeros(3)}
    >>> flags = {"a": np.array([0, 0, 0], bool), "b": np.array([0, 0, 1], bool),
    ...          "c": np.zeros(3, bool)}
    >>> row, = score_by_outcome("dave2", "vae", runs, scores, flags, (0.3, 0.6))
    >>> row.runs, row.misbehaved, row.survived_max, row.misbehaved_max_before
    (2, 1, 0.5, 0.9)
    >>> row.survived_above_top_band
    0
    """
    rows = []
    for label in sorted({r.setting.label for r in runs if r.setting}):
        keys = [r.key for r in runs if r.setting and r.setting.label == label]
        survived, failed = [], []
        for k in keys:
            onsets = np.flatnonzero(flags[k])
            if len(scores[k]) == 0:
                continue
            if len(onsets) == 0:
                survived.append(float(np.max(scores[k])))
            elif onsets[0] > 0:
                failed.append(float(np.max(scores[k][: onsets[0]])))
        rows.append(
            OutcomeRow(
                ads=ads,
                detector=detector,
                anomaly=label,
                runs=len(keys),
                misbehaved=len(keys) - len(survived),
                survived_max=float(np.median(survived)) if survived else None,
                misbehaved_max_before=float(np.median(failed)) if failed else None,
                survived_above_top_band=int(sum(v >= cuts[-1] for v in survived)),
                top_band=float(cuts[-1]),
            )
        )
    return rows


def _labels(runs: Sequence[RecordedRun]) -> list[str]:
    """The anomaly labels of ``runs``, in the order they first appear (the campaign's)."""
    return list(dict.fromkeys(r.setting.label for r in runs if r.setting))


def _failed(flags: np.ndarray) -> bool:
    return bool(np.any(np.asarray(flags, bool)))


def survival_rows(
    approach: Approach,
    ads: str,
    detector: str,
    scored: ScoredRuns,
    threshold: float,
    protocol: WindowProtocol,
) -> list[SurvivalRow]:
    """Survival-aware prediction of one approach whose per-frame scores (``scored``) are
    compared with ``threshold``: positives are the anomaly windows before each misbehaviour of
    the anomalous runs that misbehave; negatives are the normal windows of the nominal runs
    *and* of the anomalous runs the ADS survives (no misbehaviour flag at all), with the window
    protocol of :func:`~.metrics.evaluate`. One row over all anomalies (``anomaly="all"``),
    then one per anomaly label (its failing and surviving runs, and every nominal run).

    >>> from deepguard.testbed.config import AnomalySetting
    >>> fog = AnomalySetting(kind="fog")
    >>> runs = [RecordedRun(fog, 1, "fails"), RecordedRun(fog, 2, "copes"),
    ...         RecordedRun(None, 1, "nominal")]
    >>> crash = np.zeros(40, bool); crash[30] = True
    >>> flags = {"fails": crash, "copes": np.zeros(40, bool), "nominal": np.zeros(40, bool)}
    >>> scores = {"fails": np.full(40, 0.9), "copes": np.full(40, 0.9),
    ...           "nominal": np.zeros(40)}
    >>> p = WindowProtocol(fps=10, reaction_seconds=0.5, anomaly_seconds=1, normal_seconds=1)
    >>> scored = ScoredRuns(runs, scores, flags)
    >>> row = survival_rows("DeepGuard", "dave2", "vae", scored, 0.5, p)[0]
    >>> row.anomaly, (row.tp, row.fp, row.tn, row.fn), row.precision
    ('all', (1, 1, 4, 0), 0.5)
    """
    who = {"approach": approach, "ads": ads, "detector": detector, "threshold": threshold}
    runs, flags = scored.runs, scored.flags
    nominal = [r for r in runs if not r.setting]
    rows = []
    for anomaly, anomalous in _anomaly_groups(runs).items():
        failing = scored.traces([r for r in anomalous if _failed(flags[r.key])])
        survivors = scored.traces([r for r in anomalous if not _failed(flags[r.key])])
        negatives = survivors + scored.traces(nominal)
        m = evaluate(failing, negatives, threshold, protocol)
        first = evaluate([_first_episode(t) for t in failing], negatives, threshold, protocol)
        counts = {"failing_runs": len(failing), "survivor_runs": len(survivors)}
        rows.append(
            SurvivalRow(
                **who,
                anomaly=anomaly,
                **_survival_metrics(m, first),
                **counts,
                nominal_runs=len(nominal),
            )
        )
    return rows


def _anomaly_groups(runs: Sequence[RecordedRun]) -> dict[str, list[RecordedRun]]:
    """The anomalous runs of ``runs`` (``"all"``), then those of each anomaly label."""
    groups = {"all": [r for r in runs if r.setting]}
    for label in _labels(runs):
        groups[label] = [r for r in groups["all"] if r.setting and r.setting.label == label]
    return groups


def _survival_metrics(m: PredictionMetrics, first: PredictionMetrics) -> dict[str, Any]:
    """A survival row's measures: ``m`` over every misbehaviour, ``first`` over the first of
    each failing run."""
    return {
        "auc_prc": m.auc_prc,
        "precision": m.precision,
        "tpr": m.tpr,
        "fpr": m.fpr,
        "tp": m.tp,
        "fp": m.fp,
        "tn": m.tn,
        "fn": m.fn,
        "first_onset_auc_prc": first.auc_prc,
        "first_onset_tpr": first.tpr,
    }


def _first_episode(trace: RunTrace) -> RunTrace:
    """A failing run up to and including its first misbehaviour (one positive window).

    >>> t = _first_episode(RunTrace(np.arange(6.0), np.array([0, 0, 1, 0, 1, 0], bool)))
    >>> t.scores.tolist(), t.misbehaviour.tolist()
    ([0.0, 1.0, 2.0], [False, False, True])
    """
    onsets = np.flatnonzero(np.asarray(trace.misbehaviour, bool))
    end = int(onsets[0]) + 1 if len(onsets) else len(trace.scores)
    return RunTrace(trace.scores[:end], np.asarray(trace.misbehaviour, bool)[:end])


def survivor_rows(
    ads: str,
    runs: Sequence[RecordedRun],
    flags: Mapping[str, np.ndarray],
    ramp_start: int,
    ramp_steps: int,
    steps: int,
) -> list[SurvivorRow]:
    """How a survivor of a finite run is decided, per anomaly label of ``runs``: the ramp
    reaches full intensity at step ``ramp_start + ramp_steps``, so a run of ``steps`` steps is
    exposed to it for ``exposure_steps = steps - ramp_start - ramp_steps``; of the failing
    runs, those whose first misbehaviour came at full intensity say how long the ADS may
    cope before failing (``latest_onset_after_full``: the longest). A survivor is taken to be
    one (``stable``) when the exposure is at least twice that, or when no run failed at full
    intensity.

    >>> from deepguard.testbed.config import AnomalySetting
    >>> fog = AnomalySetting(kind="fog")
    >>> runs = [RecordedRun(fog, 1, "a"), RecordedRun(fog, 2, "b"), RecordedRun(None, 1, "n")]
    >>> late = np.zeros(600, bool); late[450] = True
    >>> flags = {"a": late, "b": np.zeros(600, bool), "n": np.zeros(600, bool)}
    >>> row, = survivor_rows("dave2", runs, flags, ramp_start=100, ramp_steps=300, steps=600)
    >>> row.survived, row.exposure_steps, row.latest_onset_after_full, row.stable
    (1, 200, 50, True)
    """
    full = ramp_start + ramp_steps
    exposure = max(0, steps - full)
    rows = []
    for label in _labels(runs):
        keys = [r.key for r in runs if r.setting and r.setting.label == label]
        firsts = [
            int(np.flatnonzero(np.asarray(flags[k], bool))[0]) for k in keys if _failed(flags[k])
        ]
        after = [first - full for first in firsts if first >= full]
        latest = max(after) if after else None
        rows.append(
            SurvivorRow(
                ads=ads,
                anomaly=label,
                runs=len(keys),
                survived=len(keys) - len(firsts),
                exposure_steps=exposure,
                onsets_after_full=len(after),
                latest_onset_after_full=latest,
                stable=latest is None or exposure >= 2 * latest,
            )
        )
    return rows
