"""The score-and-level plot of ``report.md``: one guarded run, one panel per signal the guard
reads (its score and its own cut points, labelled with their band names, values and rates), the
guard's named levels as the background (paper Figs. 2/4). :func:`score_level_figure` returns the
figure, drawn and not saved.

>>> spread_labels([0.50, 0.51, 0.52], gap=0.05)
[0.46, 0.51, 0.56]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from .report_tables import format_cell
from .report_traces import GuardedTrace, SignalTrace

__all__ = [
    "LABEL_GAP",
    "detector_note",
    "level_colour",
    "pyplot",
    "row_major",
    "score_level_figure",
    "spread_labels",
]

_GREEN, _MANUAL = "#d9f0d3", "#cfe3ff"
#: The colours of the levels above NOMINAL run from yellow through orange to red.
_RAMP = ((0xFF, 0xF3, 0xB0), (0xFF, 0xD1, 0x9A), (0xF4, 0xA3, 0xA3))
#: Smallest vertical distance between two cut-point labels (axes fraction).
LABEL_GAP = 0.09


def pyplot() -> Any:
    """matplotlib's pyplot on the Agg backend (no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def level_colour(level: int, levels: int) -> str:
    """Background colour of guard level ``level`` of ``levels`` (0: NOMINAL, green; the top
    level red).

    >>> [level_colour(i, 3) for i in range(4)]
    ['#d9f0d3', '#fff3b0', '#ffd19a', '#f4a3a3']
    """
    if level <= 0:
        return _GREEN
    t = 0.0 if levels <= 1 else min(1.0, (level - 1) / (levels - 1)) * (len(_RAMP) - 1)
    i = min(int(t), len(_RAMP) - 2)
    a, b = _RAMP[i], _RAMP[i + 1]
    mixed = (round(x + (y - x) * (t - i)) for x, y in zip(a, b))
    return "#" + "".join(f"{c:02x}" for c in mixed)


def spread_labels(positions: Sequence[float], gap: float = LABEL_GAP) -> list[float]:
    """Label heights (axes fraction) at least ``gap`` apart, each as close to its own
    position as that allows, in the same order (positions sorted ascending).

    >>> spread_labels([0.1, 0.6])
    [0.1, 0.6]
    """
    out: list[float] = []
    for p in positions:
        out.append(max(p, out[-1] + gap) if out else p)
    # centre each cluster of pushed labels on its positions (a cluster: labels a gap apart)
    start = 0
    for end in range(1, len(out) + 1):
        if end == len(out) or out[end] - out[end - 1] > gap + 1e-9:
            shift = sum(positions[start:end]) / (end - start) - sum(out[start:end]) / (end - start)
            floor = out[start - 1] + gap if start else -math.inf
            shift = max(shift, floor - out[start])
            out[start:end] = [round(v + shift, 6) for v in out[start:end]]
            start = end
    # and none above the panel's top: push the highest down (the others follow)
    for i in reversed(range(len(out))):
        ceiling = 1.0 if i == len(out) - 1 else out[i + 1] - gap
        out[i] = round(min(out[i], ceiling), 6)
    return out


def _segments(trace: GuardedTrace) -> list[tuple[int, int, str]]:
    """Runs of steps with the same background: (first step, last step, colour)."""
    levels = len(trace.level_labels) - 1
    colours = [
        _MANUAL if mode == "manual" else level_colour(level, levels)
        for level, mode in zip(trace.level, trace.mode)
    ]
    segments: list[tuple[int, int, str]] = []
    for i, colour in enumerate(colours):
        if segments and segments[-1][2] == colour and segments[-1][1] == i - 1:
            segments[-1] = (segments[-1][0], i, colour)
        else:
            segments.append((i, i, colour))
    return segments


def _cut_label(signal: SignalTrace, i: int) -> str:
    text = f"{signal.bands[i]} = {format_cell(signal.cuts[i])}"
    return text + (f" (FAR {signal.far[i]:g})" if i < len(signal.far) else "")


def _signal_panel(ax: Any, trace: GuardedTrace, signal: SignalTrace) -> None:
    """One signal's panel: the levels as background, its score (log scale) and its cuts."""
    for first, last, colour in _segments(trace):
        ax.axvspan(first - 0.5, last + 0.5, color=colour, lw=0)
    positive = [s for s in signal.scores if math.isfinite(s) and s > 0]
    floor = min([*signal.cuts, *positive] or [1e-6]) / 3
    top = max([*signal.cuts, *positive] or [1.0]) * 2
    ax.plot(
        [max(s, floor) if math.isfinite(s) else math.nan for s in signal.scores],
        color="black",
        lw=0.8,
        label="score",
    )
    ax.set_yscale("log")
    ax.set_ylim(floor, top)
    span = math.log(top / floor)
    heights = spread_labels([math.log(c / floor) / span for c in signal.cuts])
    for i, (cut, height) in enumerate(zip(signal.cuts, heights)):
        ax.axhline(cut, ls="--", lw=0.7, color="dimgrey", label="cut point")
        ax.annotate(
            _cut_label(signal, i),
            xy=(1.0, cut),
            xycoords=("axes fraction", "data"),
            xytext=(1.02, height),
            textcoords="axes fraction",
            va="center",
            fontsize=7,
            arrowprops={"arrowstyle": "-", "lw": 0.5, "color": "dimgrey"},
        )
    for step in trace.misbehaviours:
        ax.axvline(step, color="crimson", lw=0.9, ls=":", label="misbehaviour")
    role = " (advisory)" if signal.role == "advisory" else ""
    ax.set_ylabel(f"{signal.name}{role}", fontsize=8)
    ax.tick_params(labelsize=7)


def row_major(items: list[Any], rows: int) -> list[Any]:
    """``items`` ordered so that a legend of ``rows`` rows (filled column by column) reads them
    row by row.

    >>> row_major([1, 2, 3, 4, 5], 2)
    [1, 4, 2, 5, 3]
    """
    cols = math.ceil(len(items) / rows)
    grid = [items[r * cols : (r + 1) * cols] for r in range(rows)]
    return [row[c] for c in range(cols) for row in grid if c < len(row)]


def score_level_figure(trace: GuardedTrace, ads: str = "", campaign: str = "") -> Any:
    """The figure of one guarded run: one panel per signal the guard reads (its score, log
    scale, and its own cut points, labelled with their band names and values), the guard's
    level as the background of every panel, and a legend naming the guard's levels."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    plt = pyplot()
    panels = trace.panels
    fig, axes = plt.subplots(
        len(panels), 1, figsize=(9.5, 1.4 + 1.9 * len(panels)), sharex=True, squeeze=False
    )
    for ax, signal in zip(axes[:, 0], panels):
        _signal_panel(ax, trace, signal)
    axes[-1, 0].set_xlabel("step", fontsize=8)
    labels = trace.level_labels
    handles: list[Any] = [
        Patch(color=level_colour(i, len(labels) - 1), label=name) for i, name in enumerate(labels)
    ]
    handles += [
        Patch(color=_MANUAL, label="the human drives"),
        Line2D([], [], color="black", lw=0.8, label="score"),
        Line2D([], [], color="dimgrey", lw=0.7, ls="--", label="cut point"),
    ]
    if trace.misbehaviours:
        handles.append(Line2D([], [], color="crimson", lw=0.9, ls=":", label="misbehaviour"))
    rows = 1 if len(handles) <= 9 else 2
    fig.legend(
        handles=row_major(handles, rows),
        loc="lower center",
        ncol=math.ceil(len(handles) / rows),
        fontsize=7,
        frameon=False,
    )
    who = f"{ads} guarded by {trace.spec or 'the guard'}{detector_note(trace)}"
    where = f"run {trace.run}" if trace.run else "first anomalous run"
    head = f"{campaign}: " if campaign else ""
    fig.suptitle(
        f"{head}{who}, {where}\nbackground: the guard's level; dashed: each signal's own cut "
        "points (score units)",
        fontsize=9,
    )
    height = fig.get_figheight()
    bottom = (0.55 + 0.2 * rows) / height
    fig.subplots_adjust(left=0.09, right=0.77, top=1 - 0.62 / height, bottom=bottom)
    return fig


def detector_note(trace: GuardedTrace) -> str:
    """`` (novelty: <detector>)`` for a guard that reads novelty, `` (detector <name>)`` for
    one that does not, ``""`` without a detector."""
    if not trace.detector:
        return ""
    reads = any(s.name == "novelty" for s in trace.signals)
    return f" (novelty: {trace.detector})" if reads else f" (detector {trace.detector})"
