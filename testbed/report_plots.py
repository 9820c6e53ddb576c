"""The plots of ``report.md`` (matplotlib, Agg backend): a guarded run's signals and levels
(:mod:`.report_run_plot`, paper Figs. 2/4), TPR/FPR per approach (Fig. 8) and AUC-PRC and TPR
over time to misbehaviour (Fig. 9). Each plot's title says which campaign and which run(s) it
shows; each ``*_figure`` function returns the figure, drawn and not saved, and
:func:`write_plots` writes them all.

>>> trace_plot_name("dave2", "vae")
'score-levels-dave2-vae.png'
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .report_run_plot import (
    LABEL_GAP,
    detector_note,
    level_colour,
    pyplot,
    row_major,
    score_level_figure,
    spread_labels,
)
from .report_tables import format_cell
from .report_traces import GuardedTrace
from .results import CampaignResults, PredictionRow, SurvivalRow, TTMRow

__all__ = [
    "LABEL_GAP",
    "detector_note",
    "level_colour",
    "score_level_figure",
    "spread_labels",
    "trace_plot_name",
    "tpr_fpr_figure",
    "ttm_figure",
    "ttm_series",
    "write_plots",
]


def _save(fig: Any, out: Path, name: str) -> str:
    fig.savefig(out / name, dpi=110)
    pyplot().close(fig)
    return name


def _identical(pairs: Sequence[tuple[float | None, float | None]]) -> str:
    """A note for a panel whose rows all have the same (TPR, FPR); ``""`` otherwise."""
    if len(pairs) < 2 or len(set(pairs)) > 1:
        return ""
    tpr, fpr = pairs[0]
    return f"\nall {len(pairs)} rows identical: TPR {format_cell(tpr)}, FPR {format_cell(fpr)}"


def _bar_panel(ax: Any, labels: list[str], pairs: list[tuple[Any, Any]], title: str) -> None:
    ys = range(len(labels))
    for offset, k, name in ((-0.2, 0, "TPR"), (0.2, 1, "FPR")):
        values = [p[k] for p in pairs]
        bars = ax.barh([y + offset for y in ys], [v or 0 for v in values], 0.4, label=name)
        ax.bar_label(bars, [format_cell(v) for v in values], fontsize=6, padding=2)
    ax.set_yticks(list(ys), labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlim(0, 1.4)  # the right end holds the legend, clear of the bars' labels
    ax.set_xticks([0, 0.2, 0.4, 0.6, 0.8, 1.0])
    ax.set_title(title + _identical(pairs), fontsize=8)
    ax.legend(fontsize=7, loc="center right")


def tpr_fpr_figure(
    table4: Sequence[PredictionRow], survival: Sequence[SurvivalRow], campaign: str = ""
) -> Any:
    """TPR and FPR at θ per approach: Table 4's window protocol (survivors ignored) and, when
    there are survival rows, the survival-aware rows over all anomalies (survivors' windows are
    negatives; a guard's alarm is its stop level). A panel whose rows are all equal says so."""
    plt = pyplot()
    overall = [r for r in survival if r.anomaly == "all"]
    panels = [
        (
            [f"{r.approach} {r.ads}/{r.detector}" for r in table4],
            [(r.tpr, r.fpr) for r in table4],
            "Table 4: window protocol, survivors ignored",
        )
    ]
    if overall:
        panels.append(
            (
                [
                    f"{r.approach} {r.ads}" + (f"/{r.detector}" if r.detector else "")
                    for r in overall
                ],
                [(r.tpr, r.fpr) for r in overall],
                "survival-aware, all anomalies: survivors' windows are negatives;\n"
                "a guard alarms at its stop level",
            )
        )
    sizes = [len(p[0]) + 1.5 for p in panels]
    fig, axes = plt.subplots(
        len(panels),
        1,
        figsize=(8, 1.0 + 0.3 * sum(sizes)),
        squeeze=False,
        gridspec_kw={"height_ratios": sizes},
    )
    for ax, (labels, pairs, title) in zip(axes[:, 0], panels):
        _bar_panel(ax, labels, pairs, title)
    head = f"{campaign}: " if campaign else ""
    fig.suptitle(f"{head}TPR / FPR at θ (every unguarded run of the campaign)", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.12 / fig.get_figheight()))
    return fig


#: Line styles per approach of the TTM plot, so that coinciding lines stay apart.
_STYLES = (("o", "-"), ("s", "--"), ("^", ":"), ("D", "-."), ("v", "-"), ("P", "--"))


def ttm_series(ttm: Sequence[TTMRow]) -> dict[str, list[tuple[float, Any, Any]]]:
    """One series per approach × ADS / detector: (TTM, AUC-PRC, TPR) in TTM order, the label
    saying ``(same as …)`` when the series equals an earlier one in both.

    >>> rows = [TTMRow(approach=a, ads="dave2", detector="vae", ttm_seconds=1.0, auc_prc=0.9,
    ...                tpr=1.0) for a in ("DeepGuard", "SelfOracle")]
    >>> list(ttm_series(rows))
    ['DeepGuard dave2/vae', 'SelfOracle dave2/vae (same as DeepGuard dave2/vae)']
    """
    groups: dict[str, list[tuple[float, Any, Any]]] = {}
    for row in ttm:
        label = f"{row.approach} {row.ads}/{row.detector}"
        groups.setdefault(label, []).append((row.ttm_seconds, row.auc_prc, row.tpr))
    out: dict[str, list[tuple[float, Any, Any]]] = {}
    for label, points in groups.items():
        points = sorted(points, key=lambda p: p[0])
        twin = next((k for k, v in out.items() if v == points), None)
        out[f"{label} (same as {twin.split(' (same')[0]})" if twin else label] = points
    return out


def ttm_figure(ttm: Sequence[TTMRow], campaign: str = "") -> Any:
    """AUC-PRC and TPR over time to misbehaviour, one line per approach × ADS / detector: a
    colour per ADS / detector, a marker and line style per approach, each approach's points
    shifted a little along the time axis so that equal lines do not hide each other (and the
    legend names them)."""
    plt = pyplot()
    series = ttm_series(ttm)
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6 + 0.16 * math.ceil(len(series) / 3)))
    approaches = list(dict.fromkeys(r.approach for r in ttm))
    groups = list(dict.fromkeys(f"{r.ads}/{r.detector}" for r in ttm))
    times = sorted({r.ttm_seconds for r in ttm})
    step = min((b - a for a, b in zip(times, times[1:])), default=1.0)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, k, name in ((axes[0], 1, "AUC-PRC"), (axes[1], 2, "TPR at θ")):
        values = []
        for label, points in series.items():
            approach, group = label.split(" ")[:2]
            i = approaches.index(approach)
            marker, line = _STYLES[i % len(_STYLES)]
            dodge = (i - (len(approaches) - 1) / 2) * 0.04 * step
            ys = [p[k] if p[k] is not None else math.nan for p in points]
            values += [v for v in ys if math.isfinite(v)]
            ax.plot(
                [p[0] + dodge for p in points],
                ys,
                marker=marker,
                ls=line,
                ms=4,
                lw=1,
                color=colours[groups.index(group) % len(colours)],
                label=label,
            )
        undefined = sorted({p[0] for v in series.values() for p in v if p[k] is None})
        if undefined:
            ax.text(
                0.02,
                0.03,
                f"undefined at {', '.join(f'{t:g}' for t in undefined)} s (in some row): no "
                "anomaly window that early",
                transform=ax.transAxes,
                fontsize=6.5,
                color="dimgrey",
            )
        ax.set_xlim(times[0] - step / 2, times[-1] + step / 2)
        # at least 0.1 of the axis: a difference of 0.001 does not fill the panel
        lo, hi = (min(values), max(values)) if values else (0.0, 1.0)
        pad = max(hi - lo, 0.1) * 0.15
        ax.set_ylim(max(-0.02, min(lo, hi - 0.1) - pad), min(1.02, hi + pad))
        ax.set(xlabel="time to misbehaviour (s)", ylabel=name, title=f"{name} over TTM")
        ax.title.set_fontsize(9)
    handles, labels = axes[0].get_legend_handles_labels()
    rows = math.ceil(len(handles) / 3)
    fig.legend(
        row_major(handles, rows),
        row_major(labels, rows),
        loc="lower center",
        ncol=min(3, len(handles)),
        fontsize=6.5,
        frameon=False,
    )
    head = f"{campaign}: " if campaign else ""
    fig.suptitle(
        f"{head}every unguarded run of the campaign (points of each approach shifted slightly "
        "in time)",
        fontsize=9,
    )
    height = fig.get_figheight()
    fig.subplots_adjust(
        left=0.07,
        right=0.98,
        wspace=0.25,
        top=1 - 0.55 / height,
        bottom=(0.6 + 0.16 * rows) / height,
    )
    return fig


def trace_plot_name(ads: str, key: str) -> str:
    """The file of the score-and-level plot of the guarded trace ``(ads, key)``.

    >>> trace_plot_name("dave2", "vae-deepguard-aware")
    'score-levels-dave2-vae-deepguard-aware.png'
    """
    return f"score-levels-{ads}-{key}.png"


def write_plots(
    results: CampaignResults, traces: Mapping[tuple[str, str], GuardedTrace], out: Path
) -> list[str]:
    """Write the plots to ``out``; their file names (``score-levels-<ads>-<key>.png`` per
    guarded trace, ``tpr-fpr.png``, ``auc-prc-ttm.png``, ``frontier.png`` with frontier rows)."""
    campaign = results.meta.campaign
    written = [
        _save(score_level_figure(t, ads, campaign), out, trace_plot_name(ads, key))
        for (ads, key), t in traces.items()
    ]
    if results.table4:
        fig = tpr_fpr_figure(results.table4, results.survival, campaign)
        written.append(_save(fig, out, "tpr-fpr.png"))
    if results.ttm:
        written.append(_save(ttm_figure(results.ttm, campaign), out, "auc-prc-ttm.png"))
    if results.frontier:
        from .report_frontier import FRONTIER_PLOT, frontier_figure

        written.append(_save(frontier_figure(results.frontier, campaign), out, FRONTIER_PLOT))
    return written
