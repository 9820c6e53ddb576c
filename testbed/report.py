"""``report.md`` and its plots for a campaign's results (matplotlib, Agg backend).

Tables (:mod:`.report_tables`): Table 4, the survival-aware prediction, Table 5 per guard spec
and per anomaly, how survivors are decided, DeepGuard's score by outcome. Plots: score over time
with θ and the bands coloured by guard level (paper Figs. 2/4), TPR/FPR bars per approach
(Fig. 8), AUC-PRC over time-to-misbehaviour (Fig. 9).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .report_tables import (
    T5_COLUMNS,
    markdown_table,
    prevention_lines,
    survival_lines,
    survivor_lines,
)
from .report_tables import format_cell as _cell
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


@dataclass(frozen=True)
class GuardedTrace:
    """One guarded run for the score-and-level plot: the filtered score, the guard level and
    the driving mode per step, and the monitor's cut points."""

    scores: list[float]
    level: list[int]
    mode: list[str]
    cuts: tuple[float, ...]


#: Band colours of the score-and-level plot, per guard level (the human driving: blue).
_LEVEL_COLOURS = {0: "#d9f0d3", 1: "#fff3b0", 2: "#ffd19a", 3: "#f4a3a3"}
_MANUAL_COLOUR = "#cfe3ff"


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _cut_names(cuts: tuple[float, ...]) -> tuple[str, ...]:
    return ("θ = B1", "B1+", "B2", "B3") if len(cuts) == 4 else ("θ = B1", "B2", "B3")


def _score_level_plot(ads: str, det: str, trace: GuardedTrace, out: Path) -> str:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 3.2))
    for i, (level, mode) in enumerate(zip(trace.level, trace.mode)):
        colour = _MANUAL_COLOUR if mode == "manual" else _LEVEL_COLOURS.get(level, "white")
        ax.axvspan(i - 0.5, i + 0.5, color=colour, lw=0)
    # log scale: the bands sit close together near θ while an anomaly drives the score
    # an order of magnitude above them
    floor = min(trace.cuts) / 10 if trace.cuts else 1e-6
    ax.plot([max(v, floor) for v in trace.scores], color="black", lw=0.8, label="AR-filtered score")
    ax.set_yscale("log")
    for cut, name in zip(trace.cuts, _cut_names(trace.cuts)):
        ax.axhline(cut, ls="--", lw=0.7, color="grey")
        ax.text(len(trace.scores), cut, f" {name}", va="center", fontsize=7)
    ax.set(
        xlabel="step",
        ylabel="score",
        title=f"Guarded {ads} with {det}: score and level\n"
        "(green N, yellow L1, orange L2, red L3, blue: the human drives)",
    )
    ax.title.set_fontsize(9)
    fig.tight_layout()
    name = f"score-levels-{ads}-{det}.png"
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return name


def _tpr_fpr_plot(table4: Sequence[PredictionRow], out: Path) -> str:
    plt = _pyplot()
    many = len(table4) > 8  # a full campaign: one narrow bar pair per row, labels upright
    fig, ax = plt.subplots(figsize=(max(9, 0.3 * len(table4)), 5 if many else 3.5))
    sep = " " if many else "\n"
    labels = [f"{r.approach}{sep}{r.ads}/{r.detector}" for r in table4]
    x = range(len(table4))
    ax.bar([i - 0.2 for i in x], [r.tpr or 0 for r in table4], 0.4, label="TPR")
    ax.bar([i + 0.2 for i in x], [r.fpr or 0 for r in table4], 0.4, label="FPR")
    ax.set_xticks(list(x), labels, fontsize=7, rotation=90 if many else 0)
    ax.set(ylim=(0, 1), title="TPR / FPR at θ(FAR)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "tpr-fpr.png", dpi=110)
    plt.close(fig)
    return "tpr-fpr.png"


def _ttm_plot(ttm: Sequence[TTMRow], out: Path) -> str:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.5))
    groups: dict[str, list[TTMRow]] = {}
    for row in ttm:
        groups.setdefault(f"{row.approach} {row.ads}/{row.detector}", []).append(row)
    for label, rows in groups.items():
        ax.plot(
            [r.ttm_seconds for r in rows],
            [r.auc_prc if r.auc_prc is not None else math.nan for r in rows],
            marker="o",
            label=label,
        )
    ax.set(xlabel="time to misbehaviour (s)", ylabel="AUC-PRC", title="AUC-PRC over TTM")
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(out / "auc-prc-ttm.png", dpi=110)
    plt.close(fig)
    return "auc-prc-ttm.png"


def _plots(
    results: CampaignResults, traces: Mapping[tuple[str, str], GuardedTrace], out: Path
) -> list[str]:
    """Write the plots to ``out``; their file names."""
    written = [_score_level_plot(ads, det, t, out) for (ads, det), t in traces.items()]
    if results.table4:
        written.append(_tpr_fpr_plot(results.table4, out))
    if results.ttm:
        written.append(_ttm_plot(results.ttm, out))
    return written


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
    plots = _plots(results, traces, out)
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
        *_outcome_lines(results.score_by_outcome),
    ]
    for name in plots:
        lines += [f"![{name}]({name})", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
