"""``report.md`` and its plots for a campaign's results.

A summary first (:mod:`.report_summary`: what each table and figure says, from the run's own
numbers), then the tables (:mod:`.report_tables`): Table 4, the survival-aware prediction,
Table 5 per guard spec and per anomaly, how survivors are decided, the frontier of each guard's
operating points (:mod:`.report_frontier`), DeepGuard's score by outcome;
then the plots (:mod:`.report_plots`): every signal a guard reads along a guarded run, with its
own cut points, coloured by the guard's named levels (paper Figs. 2/4), TPR/FPR per approach
(Fig. 8), AUC-PRC and TPR over time to misbehaviour (Fig. 9).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from .report_frontier import frontier_lines
from .report_plots import write_plots
from .report_summary import summary_lines
from .report_tables import (
    T5_COLUMNS,
    markdown_table,
    prevention_lines,
    survival_lines,
    survivor_lines,
)
from .report_tables import format_cell as _cell
from .report_traces import GuardedTrace
from .results import CampaignResults, OutcomeRow, PredictionRow, TTMRow

__all__ = [
    "OUTCOME_COLUMNS",
    "T4_COLUMNS",
    "T5_COLUMNS",
    "GuardedTrace",
    "comparison_lines",
    "markdown_table",
    "write_report",
]

T4_COLUMNS = (
    "approach",
    "ads",
    "detector",
    "auc_prc",
    "auc_prc_frames",
    "tp",
    "fp",
    "tn",
    "fn",
    "tpr",
    "fpr",
    "f1",
    "precision",
)


OUTCOME_COLUMNS = (
    "ads",
    "detector",
    "anomaly",
    "runs",
    "misbehaved",
    "survived_max",
    "misbehaved_max_before",
    "survived_above_top_band",
    "top_band",
)


def _verdict(a: float | None, b: float | None, digits: int = 3) -> str:
    if a is None or b is None or math.isnan(a) or math.isnan(b):
        return "n/a"
    a, b = round(a, digits), round(b, digits)
    return "tie" if a == b else ("DeepGuard higher" if a > b else "SelfOracle higher")


def comparison_lines(table4: Sequence[PredictionRow], ttm: Sequence[TTMRow]) -> list[str]:
    """One line per ADS × detector: DeepGuard against SelfOracle, same detector, same frames.

    >>> row = PredictionRow(approach="DeepGuard", ads="dave2", detector="vae", threshold=0.01,
    ...                     auc_prc=1.0, tp=1, fp=0, tn=1, fn=0, tpr=1.0, fpr=0.0, f1=1.0,
    ...                     precision=1.0, auc_prc_frames=0.9)
    >>> rows = [row, row.model_copy(update={"approach": "SelfOracle", "auc_prc_frames": 0.8})]
    >>> comparison_lines(rows, [])[2]
    '- dave2 / vae: AUC-PRC windows 1.000 vs 1.000 (tie), frames 0.900 vs 0.800 (DeepGuard higher)'
    """
    rows = {(r.approach, r.ads, r.detector): r for r in table4}
    curve = {(r.approach, r.ads, r.detector, r.ttm_seconds): r.tpr for r in ttm}
    longest = max((r.ttm_seconds for r in ttm), default=None)
    lines = ["DeepGuard against SelfOracle (same detector, same recorded frames):", ""]
    for (approach, ads, det), dg in rows.items():
        so = rows.get(("SelfOracle", ads, det))
        if approach != "DeepGuard" or so is None:
            continue
        text = (
            f"- {ads} / {det}: AUC-PRC windows {_cell(dg.auc_prc)} vs {_cell(so.auc_prc)} "
            f"({_verdict(dg.auc_prc, so.auc_prc)}), frames {_cell(dg.auc_prc_frames)} vs "
            f"{_cell(so.auc_prc_frames)} ({_verdict(dg.auc_prc_frames, so.auc_prc_frames)})"
        )
        if longest is not None:
            a = curve.get(("DeepGuard", ads, det, longest))
            b = curve.get(("SelfOracle", ads, det, longest))
            if a is not None and b is not None:
                text += f"; TPR {longest:g} s before the misbehaviour {a:.2f} vs {b:.2f}"
        lines.append(text)
    return lines if len(lines) > 2 else []


def _outcome_lines(outcome: Sequence[OutcomeRow]) -> list[str]:
    """The score-by-outcome section (for one detector when there are several)."""
    detectors = list(dict.fromkeys(r.detector for r in outcome))
    if len(detectors) > 1:  # one detector keeps the table readable; all are in results.json
        shown = "vae" if "vae" in detectors else detectors[0]
        outcome = [r for r in outcome if r.detector == shown]
    if not outcome:
        return []
    return [
        "### DeepGuard's score in the unguarded runs, by outcome",
        "",
        "Median over runs of the highest filtered score: in runs the ADS survived, and in "
        "runs where it misbehaved, before the first misbehaviour. A survivor scoring above "
        "the top band (B3) is stopped by the guard (a needless edit); where survivors of one "
        "anomaly score above the runs that fail under another, no placement of the bands "
        "can spare them without also missing those failures."
        + (
            f" Shown for {outcome[0].detector}; every detector's rows are in "
            "results.json (`score_by_outcome`)."
            if len(detectors) > 1
            else ""
        ),
        "",
        markdown_table(outcome, OUTCOME_COLUMNS),
        "",
    ]


def write_report(
    results: CampaignResults, traces: Mapping[tuple[str, str], GuardedTrace], out: Path
) -> Path:
    """Write ``report.md`` (tables + plots) to ``out``; returns its path. ``traces``: the
    guarded run to plot per (ADS, detector)."""
    plots = write_plots(results, traces, out)
    meta = results.meta
    lines = [
        f"# DeepGuard evaluation: {meta.campaign}",
        "",
        f"Train tracks {list(meta.train_tracks)}, test tracks {list(meta.test_tracks)} "
        f"(disjoint); anomalies {', '.join(meta.anomalies)}; {meta.fps:g} fps; thresholds at "
        f"FAR {meta.threshold_far}; this invocation took {meta.seconds:.0f} s on "
        f"{meta.machine} (finished cells of an earlier, interrupted or partial run are "
        "reused, not redone).",
        "",
        *summary_lines(results, traces),
        "## Table 4 — prediction (window protocol)",
        "",
        markdown_table(results.table4, T4_COLUMNS),
        "",
        "DeepGuard: AR-filtered reconstruction error vs θ from a Gamma fit of the filtered "
        "nominal series. SelfOracle: window maximum of raw errors vs θ from a Gamma fit of raw "
        "nominal errors. DeepRoad: " + meta.deeproad_features + ". `auc_prc` scores each "
        "window by its maximum (SelfOracle's protocol); `auc_prc_frames` takes every frame of "
        "an anomaly window as a positive and every nominal frame as a negative.",
        "",
        *comparison_lines(results.table4, results.ttm),
        "",
        *survival_lines(results),
        "## Table 5 — prevention (guarded runs, same seeds and ramps)",
        "",
        *prevention_lines(results),
        *survivor_lines(results),
        *frontier_lines(results),
        *_outcome_lines(results.score_by_outcome),
    ]
    for name in plots:
        lines += [f"![{name}]({name})", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
