"""Prediction metrics after SelfOracle's window protocol (paper Table 4, Fig. 9).

Each misbehaviour (the first frame of a run of misbehaving frames) defines, going back in time,
a *reaction window* (too late to act; ignored) and before it an *anomaly window*: the
misbehaviour was predicted (TP) when an alarm (score ≥ θ) falls in the anomaly window, missed
(FN) otherwise. Nominal runs are cut into consecutive *normal windows*: a window with an alarm
is a false alarm, and consecutive alarmed windows count as one FP (one alarm episode); windows
without an alarm are TN. Window lengths are in seconds, converted with ``fps``.

AUC-PRC is threshold-free: each window is scored by its maximum score, anomaly windows are the
positives, every normal window a negative, and the area under scikit-learn's precision-recall
curve is reported (as SelfOracle does).

>>> import numpy as np
>>> protocol = WindowProtocol(fps=10, reaction_seconds=0.5, anomaly_seconds=1.0,
...                           normal_seconds=1.0)
>>> crash = np.zeros(40, bool); crash[30:33] = True
>>> scores = np.zeros(40); scores[22] = 0.9         # an alarm 0.8 s before the crash
>>> m = evaluate([RunTrace(scores, crash)], [RunTrace(np.zeros(40), np.zeros(40, bool))],
...              threshold=0.5, protocol=protocol)
>>> (m.tp, m.fn, m.fp, m.tn), m.tpr
((1, 0, 0, 4), 1.0)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field


class WindowProtocol(BaseModel):
    """Window lengths (seconds) of the evaluation protocol."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    fps: float = Field(50.0, gt=0)
    reaction_seconds: float = Field(0.5, ge=0)
    anomaly_seconds: float = Field(2.0, gt=0)
    normal_seconds: float = Field(2.0, gt=0)

    def frames(self, seconds: float) -> int:
        """Seconds to a whole number of frames (at least 1 for a positive length)."""
        return max(1, round(seconds * self.fps)) if seconds > 0 else 0


@dataclass(frozen=True)
class RunTrace:
    """One run: per-frame score (already filtered as the approach does) and misbehaviour flags."""

    scores: np.ndarray
    misbehaviour: np.ndarray

    def __post_init__(self) -> None:
        if len(self.scores) != len(self.misbehaviour):
            raise ValueError("scores and misbehaviour flags must have the same length")


@dataclass(frozen=True)
class Window:
    """A labelled stretch ``[start, end)`` of one run."""

    run: int
    start: int
    end: int
    kind: Literal["anomaly", "normal"]


def misbehaviour_onsets(flags: np.ndarray) -> list[int]:
    """Frames where a misbehaviour starts (rising edges).

    >>> misbehaviour_onsets(np.array([0, 1, 1, 0, 0, 1], bool))
    [1, 5]
    """
    flags = np.asarray(flags, bool)
    previous = np.concatenate([[False], flags[:-1]])
    return [int(i) for i in np.flatnonzero(flags & ~previous)]


def anomaly_windows(
    traces: Sequence[RunTrace], protocol: WindowProtocol, lead_seconds: float | None = None
) -> list[Window]:
    """One anomaly window per misbehaviour, ending ``lead_seconds`` (default: the reaction
    window) before it; clipped so that it never reaches back past the previous misbehaviour."""
    lead_s = protocol.reaction_seconds if lead_seconds is None else lead_seconds
    lead = round(lead_s * protocol.fps)
    length = protocol.frames(protocol.anomaly_seconds)
    windows = []
    for run, trace in enumerate(traces):
        flags = np.asarray(trace.misbehaviour, bool)
        floor = 0
        for onset in misbehaviour_onsets(flags):
            end = onset - lead
            start = max(floor, end - length)
            if end > start:
                windows.append(Window(run, start, end, "anomaly"))
            # the next window may not reach into this misbehaviour
            after = onset
            while after < len(flags) and flags[after]:
                after += 1
            floor = after
    return windows


def normal_windows(traces: Sequence[RunTrace], protocol: WindowProtocol) -> list[Window]:
    """Nominal runs cut into consecutive windows of ``normal_seconds`` (a short tail dropped)."""
    length = protocol.frames(protocol.normal_seconds)
    return [
        Window(run, start, start + length, "normal")
        for run, trace in enumerate(traces)
        for start in range(0, len(trace.scores) - length + 1, length)
    ]


def _window_max(traces: Sequence[RunTrace], windows: Sequence[Window]) -> np.ndarray:
    return np.array(
        [float(np.max(traces[w.run].scores[w.start : w.end])) for w in windows], dtype=float
    )


@dataclass(frozen=True)
class PredictionMetrics:
    """Confusion counts and the derived rates, plus the threshold-free AUC-PRC."""

    tp: int
    fp: int
    tn: int
    fn: int
    auc_prc: float

    @property
    def tpr(self) -> float:
        """Recall: predicted misbehaviours / misbehaviours."""
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else float("nan")

    @property
    def fpr(self) -> float:
        """False alarms / (false alarms + quiet normal windows)."""
        return self.fp / (self.fp + self.tn) if self.fp + self.tn else float("nan")

    @property
    def precision(self) -> float:
        """TP / (TP + FP)."""
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else float("nan")

    @property
    def f1(self) -> float:
        """Harmonic mean of precision and recall."""
        p, r = self.precision, self.tpr
        return 2 * p * r / (p + r) if p + r > 0 else 0.0

    def as_row(self) -> dict[str, float | int]:
        """The Table 4 columns."""
        return {
            "auc_prc": self.auc_prc,
            "tp": self.tp,
            "fp": self.fp,
            "tn": self.tn,
            "fn": self.fn,
            "tpr": self.tpr,
            "fpr": self.fpr,
            "f1": self.f1,
            "precision": self.precision,
        }


def auc_prc(positive_scores: np.ndarray, negative_scores: np.ndarray) -> float:
    """Area under the precision-recall curve (positives = anomaly windows).

    >>> auc_prc(np.array([0.9, 0.8]), np.array([0.1, 0.2, 0.3]))
    1.0
    """
    from sklearn.metrics import auc, precision_recall_curve

    if len(positive_scores) == 0:
        return float("nan")
    labels = np.concatenate([np.ones(len(positive_scores)), np.zeros(len(negative_scores))])
    scores = np.concatenate([positive_scores, negative_scores])
    precision, recall, _ = precision_recall_curve(labels, scores)
    return float(auc(recall, precision))


def evaluate(
    anomalous: Sequence[RunTrace],
    nominal: Sequence[RunTrace],
    threshold: float,
    protocol: WindowProtocol,
    lead_seconds: float | None = None,
) -> PredictionMetrics:
    """Window-protocol metrics for one approach at threshold ``threshold``."""
    positives = _window_max(anomalous, anomaly_windows(anomalous, protocol, lead_seconds))
    normals = normal_windows(nominal, protocol)
    negatives = _window_max(nominal, normals)
    tp = int(np.sum(positives >= threshold))
    fn = len(positives) - tp
    alarmed = negatives >= threshold
    tn = int(np.sum(~alarmed))
    # consecutive alarmed windows of the same run form one false-alarm episode
    fp = 0
    for i, window in enumerate(normals):
        if alarmed[i] and not (i > 0 and alarmed[i - 1] and normals[i - 1].run == window.run):
            fp += 1
    return PredictionMetrics(tp, fp, tn, fn, auc_prc(positives, negatives))


def frame_metrics(
    anomalous: Sequence[RunTrace],
    nominal: Sequence[RunTrace],
    threshold: float,
    protocol: WindowProtocol,
) -> PredictionMetrics:
    """Per-frame variant: every frame of an anomaly window is a positive, every nominal-run
    frame a negative; no merging of alarms."""
    windows = anomaly_windows(anomalous, protocol)
    positives = np.concatenate(
        [anomalous[w.run].scores[w.start : w.end] for w in windows] or [np.zeros(0)]
    )
    negatives = np.concatenate([t.scores for t in nominal] or [np.zeros(0)])
    tp = int(np.sum(positives >= threshold))
    fp = int(np.sum(negatives >= threshold))
    return PredictionMetrics(
        tp, fp, len(negatives) - fp, len(positives) - tp, auc_prc(positives, negatives)
    )


def ttm_curve(
    anomalous: Sequence[RunTrace],
    nominal: Sequence[RunTrace],
    threshold: float,
    protocol: WindowProtocol,
    seconds: Sequence[float] = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0),
) -> list[dict[str, float]]:
    """AUC-PRC and TPR when the anomaly window ends ``t`` seconds before the misbehaviour
    (paper Fig. 9: how early the misbehaviour is predicted)."""
    rows = []
    for ttm in seconds:
        m = evaluate(anomalous, nominal, threshold, protocol, lead_seconds=ttm)
        rows.append({"ttm_seconds": float(ttm), "auc_prc": m.auc_prc, "tpr": m.tpr})
    return rows
