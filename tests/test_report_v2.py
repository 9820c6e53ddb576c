"""report.md and its plots for v2 guards (issue 24): the score-and-level plot shows every signal
a guard reads with its own cut points and level names, the aggregate plots say when their rows
coincide, and the report opens with a summary that explains its surprising rows. Checked on the
figures' artists and the report's text, never on pixels."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deepguard.specs import load_spec, shipped_spec_path
from deepguard.specs.verdict import ResolvedBands
from deepguard.testbed.config import quick_demo_config
from deepguard.testbed.report import write_report
from deepguard.testbed.report_plots import (
    LABEL_GAP,
    score_level_figure,
    spread_labels,
    tpr_fpr_figure,
    ttm_figure,
    ttm_series,
)
from deepguard.testbed.report_summary import summary_lines
from deepguard.testbed.report_traces import GuardedTrace, SignalTrace, guarded_trace
from deepguard.testbed.results import (
    CampaignResults,
    PredictionRow,
    PreventionRow,
    SurvivalRow,
    TTMRow,
    campaign_meta,
)

STEPS = 60


def v2_trace() -> GuardedTrace:
    """A guard reading novelty and cte, with levels watch / slow / stop."""
    novelty = SignalTrace(
        "novelty",
        tuple(np.linspace(0.005, 0.1, STEPS)),
        (0.01, 0.02),
        ("B1", "B2"),
        far=(0.05, 0.01),
        role="advisory",
    )
    cte = SignalTrace(
        "cte", tuple(np.linspace(0.0, 3.0, STEPS)), (0.5, 1.0, 2.0), ("B1", "B2", "B3")
    )
    level = [0] * 20 + [1] * 15 + [2] * 15 + [3] * 10
    return GuardedTrace(
        scores=list(novelty.scores),
        level=level,
        mode=["auto"] * 50 + ["manual"] * 10,
        cuts=novelty.cuts,
        signals=(novelty, cte),
        level_names=("watch", "slow", "stop"),
        spec="my-guard",
        detector="vae",
        run="fog@1, track 1000",
        misbehaviours=(55,),
    )


def dashed_levels(ax) -> list[float]:
    """The heights of an axes' horizontal dashed lines (the cut points)."""
    return [
        float(line.get_ydata()[0])
        for line in ax.get_lines()
        if line.get_linestyle() == "--" and len(set(line.get_ydata())) == 1
    ]


def annotations(ax) -> list:
    return [c for c in ax.get_children() if type(c).__name__ == "Annotation"]


def test_a_v2_trace_gets_one_panel_per_signal_with_its_own_cuts_and_names() -> None:
    fig = score_level_figure(v2_trace(), "dave2", "demo-quick")
    novelty, cte = fig.axes
    assert dashed_levels(novelty) == pytest.approx([0.01, 0.02])
    assert dashed_levels(cte) == pytest.approx([0.5, 1.0, 2.0])
    assert [a.get_text() for a in annotations(cte)] == ["B1 = 0.500", "B2 = 1.000", "B3 = 2.000"]
    assert annotations(novelty)[0].get_text() == "B1 = 0.01 (FAR 0.05)"
    assert novelty.get_ylabel() == "novelty (advisory)" and cte.get_ylabel() == "cte"
    # the cte panel plots the cte scores, not novelty's
    assert max(cte.get_lines()[0].get_ydata()) == pytest.approx(3.0)


def test_the_legend_names_the_guards_own_levels_and_the_title_the_run() -> None:
    fig = score_level_figure(v2_trace(), "dave2", "demo-quick")
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert legend[:4] == ["NOMINAL", "watch", "slow", "stop"]
    assert "the human drives" in legend and "misbehaviour" in legend
    assert not any(t.startswith("L1") for t in legend)
    title = fig._suptitle.get_text()
    for part in ("demo-quick", "dave2", "my-guard", "vae", "fog@1, track 1000"):
        assert part in title
    assert "with vae-" not in title  # a guard is no detector


def test_close_cut_labels_are_spread_apart() -> None:
    # the calibrated guard's four cuts lie within 40 % of each other: their labels must not
    cuts = (0.0107, 0.0115, 0.0124, 0.0145)
    signal = SignalTrace(
        "novelty", tuple(np.linspace(0.005, 0.11, STEPS)), cuts, ("B1", "B1+", "B2", "B3")
    )
    trace = GuardedTrace(list(signal.scores), [0] * STEPS, ["auto"] * STEPS, cuts, (signal,))
    (ax,) = score_level_figure(trace).axes
    heights = [a.xyann[1] for a in annotations(ax)]
    assert all(b - a >= LABEL_GAP - 1e-6 for a, b in zip(heights, heights[1:]))
    assert [a.get_text().split()[0] for a in annotations(ax)] == ["B1", "B1+", "B2", "B3"]


@pytest.mark.parametrize(
    "positions", [[0.5, 0.5, 0.5], [0.1, 0.12, 0.9], [0.95, 0.97, 0.99, 1.0], [0.0, 0.3]]
)
def test_spread_labels_keep_order_and_gap(positions: list[float]) -> None:
    heights = spread_labels(positions)
    assert len(heights) == len(positions)
    assert all(b - a >= LABEL_GAP - 1e-6 for a, b in zip(heights, heights[1:]))
    assert max(heights) <= 1.0 + 1e-9


def test_a_trace_of_one_score_keeps_the_papers_band_names() -> None:
    trace = GuardedTrace([0.0, 0.07], [0, 3], ["auto", "auto"], (0.05, 0.055, 0.059, 0.069))
    (ax,) = score_level_figure(trace).axes
    assert [a.get_text().split()[0] for a in annotations(ax)] == ["B1", "B1+", "B2", "B3"]
    assert [t.get_text() for t in score_level_figure(trace).legends[0].get_texts()][:4] == [
        "NOMINAL",
        "L1",
        "L2",
        "L3",
    ]


def test_a_guarded_log_becomes_a_trace_of_every_signal_with_the_guards_bands() -> None:
    spec = load_spec(shipped_spec_path("deepguard-aware"))
    bands = {
        "novelty": ResolvedBands(cuts=(0.0107, 0.0124), zones=("N", "B1", "B2")),
        "cte": ResolvedBands(cuts=(5.4, 7.2, 8.9), zones=("N", "B1", "B2", "B3")),
    }
    log = {
        "score": np.array([0.01, 0.05, np.nan]),
        "level": np.array([0, 2, 2]),
        "mode": np.array(["auto"] * 3),
        "misbehaviour": np.array([0, 0, 1]),
        "score_novelty": np.array([0.01, 0.05, np.nan]),
        "score_cte": np.array([0.1, 2.9, 3.1]),
    }
    trace = guarded_trace(log, spec, bands, detector="vae", run="fog@1, track 1000")
    assert [s.name for s in trace.signals] == ["novelty", "cte"]
    cte = trace.signals[1]
    assert cte.cuts == (5.4, 7.2, 8.9) and cte.bands == ("B1", "B2", "B3")
    assert cte.scores == (0.1, 2.9, 3.1) and cte.top_band == "N"  # never reached its first cut
    assert trace.signals[0].role == "advisory"
    assert trace.level_labels == ("NOMINAL", "caution", "ease", "slow", "stop")
    assert trace.misbehaviours == (2,) and trace.spec == "deepguard-aware"
    assert len(score_level_figure(trace).axes) == 2


def row4(approach: str, tpr: float = 1.0, fpr: float = 0.0) -> PredictionRow:
    return PredictionRow(
        approach=approach,
        ads="dave2",
        detector="vae",
        threshold=0.01,
        auc_prc=1.0,
        tp=4,
        fp=0,
        tn=2,
        fn=0,
        tpr=tpr,
        fpr=fpr,
        f1=1.0,
        precision=1.0,
        auc_prc_frames=0.9,
    )


def survival(approach: str, auc: float, first: float, tp: int, fp: int = 0, **kw) -> SurvivalRow:
    return SurvivalRow(
        approach=approach,
        ads="dave2",
        detector=kw.get("detector", "vae"),
        anomaly="all",
        threshold=kw.get("threshold", 0.01),
        auc_prc=auc,
        precision=None if tp + fp == 0 else tp / (tp + fp),
        tpr=tp / 4,
        fpr=fp / 2,
        tp=tp,
        fp=fp,
        tn=2 - fp,
        fn=4 - tp,
        failing_runs=1,
        survivor_runs=0,
        nominal_runs=1,
        first_onset_auc_prc=first,
        first_onset_tpr=tp / 4,
    )


def test_tpr_fpr_says_when_its_rows_are_identical_and_shows_the_survival_rows() -> None:
    rows = [row4(a) for a in ("DeepGuard", "SelfOracle", "DeepRoad")]
    rows_s = [survival("DeepGuard", 1.0, 1.0, 4), survival("guard:g", 1.0, 1.0, 0, threshold=4)]
    fig = tpr_fpr_figure(rows, rows_s, "demo-quick")
    table4, aware = fig.axes
    assert "all 3 rows identical: TPR 1.000, FPR 0.000" in table4.get_title()
    assert "identical" not in aware.get_title()
    assert [t.get_text() for t in aware.get_yticklabels()] == [
        "DeepGuard dave2/vae",
        "guard:g dave2/vae",
    ]
    assert "demo-quick" in fig._suptitle.get_text()
    mixed = tpr_fpr_figure([row4("DeepGuard"), row4("SelfOracle", fpr=0.5)], [])
    assert len(mixed.axes) == 1 and "identical" not in mixed.axes[0].get_title()


def test_ttm_lines_that_coincide_are_named_and_kept_apart() -> None:
    ttm = [
        TTMRow(approach=a, ads="dave2", detector="vae", ttm_seconds=t, auc_prc=0.99, tpr=1.0)
        for a in ("DeepGuard", "SelfOracle")
        for t in (0.5, 1.0)
    ]
    assert list(ttm_series(ttm))[1] == "SelfOracle dave2/vae (same as DeepGuard dave2/vae)"
    fig = ttm_figure(ttm, "demo-quick")
    auc, tpr = fig.axes[:2]
    deepguard, selforacle = auc.get_lines()[:2]
    assert list(deepguard.get_xdata()) != list(selforacle.get_xdata())  # shifted in time
    assert deepguard.get_marker() != selforacle.get_marker()
    low, high = auc.get_ylim()
    assert high - low >= 0.1  # equal values are not blown up to fill the axis
    assert tpr.get_ylabel() == "TPR at θ"


def results_v2() -> CampaignResults:
    prevention = PreventionRow(
        ads="dave2",
        detector="vae",
        misbehaviours=4,
        predicted_pct=100.0,
        prevented_pct=0.0,
        prevented_on_road_pct=0.0,
        prevented_by_handover_pct=0.0,
        not_prevented_pct=100.0,
        nominal_interventions_per_km=10.1,
        nominal_km=1.0,
        needless_edit_pct=None,
        edits_without_cause=0,
        spec="deepguard-aware",
        prevented_of_all_pct=0.0,
        survivors=0,
        nominal_warnings_per_km=10.1,
    )
    return CampaignResults(
        table4=tuple(row4(a) for a in ("DeepGuard", "SelfOracle")),
        table5=(prevention,),
        ttm=(),
        score_by_outcome=(),
        meta=campaign_meta(quick_demo_config(), 1.0, near_miss_cte=2.0),
        survival=(
            survival("DeepGuard", 1.0, 1.0, 4),
            survival("tlc", 0.918, 0.188, 3, fp=2, detector=""),
            survival("guard:deepguard-aware", 1.0, 1.0, 0, threshold=4),
        ),
    )


def test_the_report_opens_with_a_summary_that_explains_its_surprising_rows(
    tmp_path: Path,
) -> None:
    trace = v2_trace()
    text = write_report(results_v2(), {("dave2", "vae-my-guard"): trace}, tmp_path).read_text()
    assert text.index("## Summary") < text.index("## Table 4")
    summary = text[text.index("## Summary") : text.index("## Table 4")]
    # the numbers are the run's own
    assert "guard:deepguard-aware on dave2/vae: AUC-PRC 1.000 at TPR 0.000" in summary
    assert "θ = level 4, its stop level" in summary
    assert "does not use θ" in summary and "ranks" in summary
    assert "tlc 0.918 → 0.188" in summary and "first_onset_auc_prc" in summary
    assert "predicted 100.000% and prevented 0.000%" in summary
    assert "Every row has TPR 1.000 and FPR 0.000" in summary
    assert "FPR far above the FAR 0.05" in summary and "tlc 1.000 (2/2)" in summary
    # the figure bullets say what each plot shows
    assert "`score-levels-dave2-vae-my-guard.png`: my-guard guarding dave2" in summary
    assert "cte (cuts B1 0.500, B2 1.000, B3 2.000; peak 3.000, band B3)" in summary
    assert "(NOMINAL, watch, slow and stop)" in summary
    assert (tmp_path / "score-levels-dave2-vae-my-guard.png").is_file()


def test_the_summary_is_empty_of_tables_a_results_file_lacks() -> None:
    bare = results_v2().model_copy(update={"survival": (), "table5": (), "table4": ()})
    lines = summary_lines(bare, {})
    assert lines[0] == "## Summary"
    assert not any("Table 4" in line or "Survival-aware" in line for line in lines)
