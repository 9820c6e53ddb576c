"""The campaign's tables from recorded runs: Table 4 (prediction, window protocol) with its
time-to-misbehaviour curve, Table 5 (prevention, paired unguarded/guarded runs), DeepGuard's
score by run outcome, and the check that no command was edited without cause.

Logs are the columns of a run log (:func:`deepguard.testbed.recording.read_run`).

>>> log = {"state": np.array(["NOMINAL", "L1.r0"]), "band": np.array(["N", "B1"]),
...        "intervened": np.array([0, 1]), "mode": np.array(["auto", "auto"])}
>>> edits_without_cause(log, recover_after=25)
0
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .config import CampaignConfig
from .metrics import RunTrace, WindowProtocol, evaluate, frame_metrics, ttm_curve
from .results import Approach, OutcomeRow, PredictionRow, PreventionRow, TTMRow
from .runs import RecordedRun

Log = Mapping[str, np.ndarray]

#: A run-log band that is no alarm (``nan``/empty: no verdict that step).
_QUIET_BANDS = ("N", "nan", "")


def prediction_rows(
    approach: Approach,
    ads: str,
    detector: str,
    runs: Sequence[RecordedRun],
    scores: Mapping[str, np.ndarray],
    flags: Mapping[str, np.ndarray],
    threshold: float,
    protocol: WindowProtocol,
) -> tuple[PredictionRow, list[TTMRow]]:
    """Table 4's row and the TTM curve of one approach whose per-frame ``scores`` (by cell
    key) are compared with ``threshold``; anomalous runs give the positives, nominal ones the
    negatives."""
    anomalous = [RunTrace(scores[r.key], flags[r.key]) for r in runs if r.setting]
    nominal = [RunTrace(scores[r.key], flags[r.key]) for r in runs if not r.setting]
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


def edits_without_cause(log: Log, recover_after: int) -> int:
    """Steps whose command was edited although no non-nominal verdict came since the last
    NOMINAL state (for L1/L2: within ``recover_after`` steps). Must be 0."""
    bad = 0
    last_alarm = -(10**9)
    since_nominal_alarm = False
    for i in range(len(log["state"])):
        state = str(log["state"][i])
        band = str(log["band"][i])
        if band not in _QUIET_BANDS:
            last_alarm, since_nominal_alarm = i, True
        if state == "NOMINAL":
            since_nominal_alarm = False
        if int(log["intervened"][i]) and str(log["mode"][i]) != "manual":
            latched = state in ("L3", "DISENGAGED")
            if not since_nominal_alarm and band in _QUIET_BANDS:
                bad += 1
            elif not latched and i - last_alarm > recover_after:
                bad += 1
    return bad


def _pct(a: int, b: int) -> float:
    return 100.0 * a / b if b else float("nan")


def _distance_km(log: Log, fps: float) -> float:
    return float(np.nansum(np.asarray(log["speed"], float)) / fps / 1000.0)


def _episodes(flags: np.ndarray) -> int:
    flags = np.asarray(flags, bool)
    return int(np.sum(flags & ~np.concatenate([[False], flags[:-1]])))


def _prevention_counts(
    unguarded: Sequence[Log], guarded: Sequence[Log], predicted: Sequence[bool], half: int
) -> dict[str, int]:
    """Misbehaviours of the unguarded runs and what the paired guarded runs made of them."""
    n = dict.fromkeys(("events", "predicted", "prevented", "on_road", "handover"), 0)
    n.update(survived=0, needless=0)
    for u_log, g_log, pred in zip(unguarded, guarded, predicted):
        u_onsets = np.flatnonzero(np.asarray(u_log["misbehaviour"], int))
        g_onsets = np.flatnonzero(np.asarray(g_log["misbehaviour"], int))
        modes = np.asarray(g_log["mode"]).astype(str)
        if len(u_onsets) == 0:
            n["survived"] += 1
            n["needless"] += bool(np.any(np.asarray(g_log["level"], int) >= 2))
            continue
        for m in u_onsets:
            n["events"] += 1
            if not pred:
                continue
            n["predicted"] += 1
            lo, hi = max(0, m - half), m + half
            if np.any((g_onsets >= lo) & (g_onsets <= hi)):
                continue
            n["prevented"] += 1
            handed_over = np.any(np.isin(modes[lo : hi + 1], ("disengaged", "manual")))
            n["handover" if handed_over else "on_road"] += 1
    return n


def prevention_row(
    cfg: CampaignConfig,
    ads: str,
    detector: str,
    unguarded: Sequence[Log],
    guarded: Sequence[Log],
    nominal_guarded: Sequence[Log],
    predicted: Sequence[bool],
    recover_after: int,
) -> PreventionRow:
    """Table 5 for one ADS × detector from paired unguarded / guarded runs.

    A misbehaviour of the unguarded run (at step m) counts as prevented when the guarded run
    has none within the anomaly window around m; it was prevented *by hand-over* when the
    guarded run stopped and handed over (DISENGAGED/MANUAL) in that stretch, *on the road*
    otherwise. Needless edits: anomalous runs that the unguarded ADS survived but where the
    guarded car was slowed or stopped (level ≥ 2). ``predicted``: whether DeepGuard's score
    crossed θ in each unguarded run.
    """
    half = cfg.protocol.frames(cfg.protocol.anomaly_seconds)
    n = _prevention_counts(unguarded, guarded, predicted, half)
    uncaused = sum(edits_without_cause(log, recover_after) for log in guarded)
    km = sum(_distance_km(log, cfg.protocol.fps) for log in nominal_guarded)
    interventions = sum(_episodes(np.asarray(log["intervened"], int)) for log in nominal_guarded)
    uncaused += sum(edits_without_cause(log, recover_after) for log in nominal_guarded)
    return PreventionRow(
        ads=ads,
        detector=detector,
        misbehaviours=n["events"],
        predicted_pct=_pct(n["predicted"], n["events"]),
        prevented_pct=_pct(n["prevented"], n["predicted"]),
        prevented_on_road_pct=_pct(n["on_road"], n["predicted"]),
        prevented_by_handover_pct=_pct(n["handover"], n["predicted"]),
        not_prevented_pct=_pct(n["predicted"] - n["prevented"], n["predicted"]),
        nominal_interventions_per_km=interventions / km if km else float("nan"),
        nominal_km=km,
        needless_edit_pct=_pct(n["needless"], n["survived"]),
        edits_without_cause=uncaused,
    )
