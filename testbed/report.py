"""``report.md`` and its plots for a campaign's results (matplotlib, Agg backend).

Plots: score over time with θ and the bands coloured by guard level (paper Figs. 2/4), TPR/FPR
bars per approach (Fig. 8), AUC-PRC over time-to-misbehaviour (Fig. 9).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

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
T5_COLUMNS = (
    "ads",
    "detector",
    "misbehaviours",
    "predicted_pct",
    "prevented_pct",
    "prevented_on_road_pct",
    "prevented_by_handover_pct",
    "not_prevented_pct",
    "nominal_interventions_per_km",
    "needless_edit_pct",
    "edits_without_cause",
)


def _cell(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "–"
        # scores (reconstruction errors) are small: keep 3 significant digits for them
        return f"{value:.3g}" if 0 < abs(value) < 0.1 else f"{value:.3f}"
    return str(value)


def markdown_table(rows: list[dict[str, Any]], columns: tuple[str, ...]) -> str:
    """A GitHub-flavoured markdown table of ``rows``.

    >>> print(markdown_table([{"a": 1, "b": 0.5, "c": 0.00681}], ("a", "b", "c")))
    | a | b | c |
    |---|---|---|
    | 1 | 0.500 | 0.00681 |
    """
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for row in rows:
        lines.append("| " + " | ".join(_cell(row.get(c, "")) for c in columns) + " |")
    return "\n".join(lines)


def _plots(results: dict[str, Any], series: dict[str, Any], out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    colours = {0: "#d9f0d3", 1: "#fff3b0", 2: "#ffd19a", 3: "#f4a3a3"}
    for key, s in series.items():
        if not key.startswith("guarded/"):
            continue
        _, ads, det = key.split("/")
        fig, ax = plt.subplots(figsize=(9, 3.2))
        scores, levels = s["scores"], s["level"]
        modes = s.get("mode", ["auto"] * len(levels))
        for i, (level, mode) in enumerate(zip(levels, modes)):
            colour = "#cfe3ff" if mode == "manual" else colours.get(level, "white")
            ax.axvspan(i - 0.5, i + 0.5, color=colour, lw=0)
        # log scale: the bands sit close together near θ while an anomaly drives the score
        # an order of magnitude above them
        floor = min(s["cuts"]) / 10 if s["cuts"] else 1e-6
        ax.plot([max(v, floor) for v in scores], color="black", lw=0.8, label="AR-filtered score")
        ax.set_yscale("log")
        for cut, name in zip(
            s["cuts"],
            ("θ = B1", "B1+", "B2", "B3")[-len(s["cuts"]) :]
            if len(s["cuts"]) == 4
            else ("θ = B1", "B2", "B3"),
        ):
            ax.axhline(cut, ls="--", lw=0.7, color="grey")
            ax.text(len(scores), cut, f" {name}", va="center", fontsize=7)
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
        written.append(name)
    t4 = results["table4"]
    if t4:
        many = len(t4) > 8  # a full campaign: one narrow bar pair per row, labels upright
        fig, ax = plt.subplots(figsize=(max(9, 0.3 * len(t4)), 5 if many else 3.5))
        sep = " " if many else "\n"
        labels = [f"{r['approach']}{sep}{r['ads']}/{r['detector']}" for r in t4]
        x = range(len(t4))
        ax.bar([i - 0.2 for i in x], [r["tpr"] or 0 for r in t4], 0.4, label="TPR")
        ax.bar([i + 0.2 for i in x], [r["fpr"] or 0 for r in t4], 0.4, label="FPR")
        ax.set_xticks(list(x), labels, fontsize=7, rotation=90 if many else 0)
        ax.set(ylim=(0, 1), title="TPR / FPR at θ(FAR)")
        ax.legend()
        fig.tight_layout()
        fig.savefig(out / "tpr-fpr.png", dpi=110)
        plt.close(fig)
        written.append("tpr-fpr.png")
    curves = results["ttm"]
    if curves:
        fig, ax = plt.subplots(figsize=(6, 3.5))
        groups: dict[str, list[dict[str, Any]]] = {}
        for row in curves:
            groups.setdefault(f"{row['approach']} {row['ads']}/{row['detector']}", []).append(row)
        for label, rows in groups.items():
            ax.plot(
                [r["ttm_seconds"] for r in rows],
                [r["auc_prc"] if r["auc_prc"] is not None else math.nan for r in rows],
                marker="o",
                label=label,
            )
        ax.set(xlabel="time to misbehaviour (s)", ylabel="AUC-PRC", title="AUC-PRC over TTM")
        ax.legend(fontsize=6)
        fig.tight_layout()
        fig.savefig(out / "auc-prc-ttm.png", dpi=110)
        plt.close(fig)
        written.append("auc-prc-ttm.png")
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


def comparison_lines(table4: list[dict[str, Any]], ttm: list[dict[str, Any]]) -> list[str]:
    """One line per ADS × detector: DeepGuard against SelfOracle, same detector, same frames.

    >>> pairs = (("DeepGuard", 0.9), ("SelfOracle", 0.8))
    >>> rows = [{"approach": a, "ads": "d", "detector": "v", "auc_prc": 1.0,
    ...          "auc_prc_frames": f, "tpr": 1.0} for a, f in pairs]
    >>> comparison_lines(rows, [])[2]
    '- d / v: AUC-PRC windows 1.000 vs 1.000 (tie), frames 0.900 vs 0.800 (DeepGuard higher)'
    """
    rows = {(r["approach"], r["ads"], r["detector"]): r for r in table4}
    curve = {(r["approach"], r["ads"], r["detector"], r["ttm_seconds"]): r["tpr"] for r in ttm}
    longest = max((r["ttm_seconds"] for r in ttm), default=None)
    lines = ["DeepGuard against SelfOracle (same detector, same recorded frames):", ""]
    for (approach, ads, det), dg in rows.items():
        so = rows.get(("SelfOracle", ads, det))
        if approach != "DeepGuard" or so is None:
            continue
        w_dg, w_so = dg.get("auc_prc"), so.get("auc_prc")
        f_dg, f_so = dg.get("auc_prc_frames"), so.get("auc_prc_frames")
        text = (
            f"- {ads} / {det}: AUC-PRC windows {_cell(w_dg)} vs {_cell(w_so)} "
            f"({_verdict(w_dg, w_so)}), frames {_cell(f_dg)} vs {_cell(f_so)} "
            f"({_verdict(f_dg, f_so)})"
        )
        if longest is not None:
            a = curve.get(("DeepGuard", ads, det, longest))
            b = curve.get(("SelfOracle", ads, det, longest))
            if a is not None and b is not None and math.isfinite(a) and math.isfinite(b):
                text += f"; TPR {longest:g} s before the misbehaviour {a:.2f} vs {b:.2f}"
        lines.append(text)
    return lines if len(lines) > 2 else []


def write_report(results: dict[str, Any], series: dict[str, Any], out: Path) -> Path:
    """Write ``report.md`` (tables + plots) to ``out``; returns its path."""
    plots = _plots(results, series, out)
    meta = results["meta"]
    lines = [
        f"# DeepGuard evaluation: {meta['campaign']}",
        "",
        f"Train tracks {meta['train_tracks']}, test tracks {meta['test_tracks']} (disjoint); "
        f"anomalies {', '.join(meta['anomalies'])}; {meta['fps']:g} fps; thresholds at FAR "
        f"{meta['threshold_far']}; this invocation took {meta['seconds']:.0f} s on "
        f"{meta['machine']} (finished cells of an earlier, interrupted or partial run are "
        "reused, not redone).",
        "",
        "## Table 4 — prediction (window protocol)",
        "",
        markdown_table(results["table4"], T4_COLUMNS),
        "",
        "DeepGuard: AR-filtered reconstruction error vs θ from a Gamma fit of the filtered "
        "nominal series. SelfOracle: window maximum of raw errors vs θ from a Gamma fit of raw "
        "nominal errors. DeepRoad: " + meta["deeproad_features"] + ". `auc_prc` scores each "
        "window by its maximum (SelfOracle's protocol); `auc_prc_frames` takes every frame of "
        "an anomaly window as a positive and every nominal frame as a negative.",
        "",
        *comparison_lines(results["table4"], results.get("ttm", [])),
        "",
        "## Table 5 — prevention (guarded runs, same seeds and ramps)",
        "",
        markdown_table(results["table5"], T5_COLUMNS),
        "",
    ]
    outcome = results.get("score_by_outcome") or []
    detectors = list(dict.fromkeys(r["detector"] for r in outcome))
    if len(detectors) > 1:  # one detector keeps the table readable; all are in results.json
        shown = "vae" if "vae" in detectors else detectors[0]
        outcome = [r for r in outcome if r["detector"] == shown]
    if outcome:
        lines += [
            "### DeepGuard's score in the unguarded runs, by outcome",
            "",
            "Median over runs of the highest filtered score: in runs the ADS survived, and in "
            "runs where it misbehaved, before the first misbehaviour. A survivor scoring above "
            "the top band (B3) is stopped by the guard (a needless edit); where survivors of one "
            "anomaly score above the runs that fail under another, no placement of the bands "
            "can spare them without also missing those failures."
            + (
                f" Shown for {outcome[0]['detector']}; every detector's rows are in "
                "results.json (`score_by_outcome`)."
                if len(detectors) > 1
                else ""
            ),
            "",
            markdown_table(outcome, OUTCOME_COLUMNS),
            "",
        ]
    for name in plots:
        lines += [f"![{name}]({name})", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
