"""The window protocol and metrics on hand-made traces, where the right answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from deepguard.testbed.metrics import (
    RunTrace,
    WindowProtocol,
    anomaly_windows,
    auc_prc,
    evaluate,
    frame_metrics,
    misbehaviour_onsets,
    normal_windows,
    ttm_curve,
)

P = WindowProtocol(fps=10, reaction_seconds=0.5, anomaly_seconds=1.0, normal_seconds=1.0)


def crash_run(n: int, onsets: list[int], alarms: list[int], length: int = 3) -> RunTrace:
    flags = np.zeros(n, bool)
    for onset in onsets:
        flags[onset : onset + length] = True
    scores = np.zeros(n)
    scores[alarms] = 1.0
    return RunTrace(scores, flags)


def quiet(n: int, alarms: list[int] = ()) -> RunTrace:
    scores = np.zeros(n)
    scores[list(alarms)] = 1.0
    return RunTrace(scores, np.zeros(n, bool))


def test_anomaly_window_sits_before_the_reaction_window() -> None:
    [w] = anomaly_windows([crash_run(60, [40], [])], P)
    assert (w.start, w.end) == (25, 35)  # 1 s ending 0.5 s before frame 40


def test_alarm_in_the_reaction_window_is_too_late() -> None:
    m = evaluate([crash_run(60, [40], [37])], [quiet(20)], 0.5, P)
    assert (m.tp, m.fn) == (0, 1)
    m = evaluate([crash_run(60, [40], [30])], [quiet(20)], 0.5, P)
    assert (m.tp, m.fn) == (1, 0)


def test_each_misbehaviour_is_one_positive_and_windows_do_not_reach_past_the_previous() -> None:
    trace = crash_run(100, [30, 45], [20])
    windows = anomaly_windows([trace], P)
    assert [(w.start, w.end) for w in windows] == [(15, 25), (33, 40)]
    m = evaluate([trace], [quiet(10)], 0.5, P)
    assert (m.tp, m.fn) == (1, 1) and m.tpr == 0.5


def test_consecutive_false_alarm_windows_count_once() -> None:
    nominal = quiet(80, alarms=[5, 15, 25, 55])  # windows 0,1,2 alarmed; window 5 alarmed
    m = evaluate([crash_run(50, [40], [30])], [nominal], 0.5, P)
    assert (m.fp, m.tn) == (2, 4)
    assert m.fpr == pytest.approx(2 / 6)
    assert m.precision == pytest.approx(1 / 3)
    assert m.f1 == pytest.approx(2 * (1 / 3) * 1 / (1 / 3 + 1))


def test_false_alarm_episodes_do_not_merge_across_runs() -> None:
    m = evaluate([crash_run(50, [40], [30])], [quiet(10, [9]), quiet(10, [0])], 0.5, P)
    assert m.fp == 2


def test_normal_windows_drop_a_short_tail() -> None:
    assert len(normal_windows([quiet(35)], P)) == 3


def test_auc_prc_is_one_for_perfect_separation_and_low_for_inverted_scores() -> None:
    assert auc_prc(np.array([0.9, 0.8]), np.array([0.1, 0.2])) == 1.0
    assert auc_prc(np.array([0.1, 0.2]), np.array([0.8, 0.9, 0.7, 0.6])) < 0.5


def test_frame_metrics_count_frames() -> None:
    m = frame_metrics([crash_run(60, [40], [30, 31])], [quiet(20, [3])], 0.5, P)
    assert (m.tp, m.fn, m.fp, m.tn) == (2, 8, 1, 19)


def test_ttm_curve_shows_how_early_the_alarm_came() -> None:
    trace = crash_run(100, [80], [55])  # alarm 2.5 s before the crash
    rows = ttm_curve([trace], [quiet(40)], 0.5, P, seconds=[0.5, 1.0, 2.0, 3.0])
    assert [r["tpr"] for r in rows] == [0.0, 0.0, 1.0, 0.0]


def test_misbehaviour_onsets_are_rising_edges() -> None:
    assert misbehaviour_onsets(np.array([1, 1, 0, 1, 0, 0, 1, 1], bool)) == [0, 3, 6]
