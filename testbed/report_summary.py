"""The summary at the top of ``report.md``: what each table and figure below shows, in prose, from
the campaign's own numbers, and why some of its rows look surprising (a threshold-free AUC-PRC
beside a TPR of 0, "all" against "first" misbehaviours, rates over a handful of windows).

Each part is a list of markdown lines, empty when the results have no such rows.

>>> from deepguard.testbed.results import SurvivalRow
>>> row = SurvivalRow(approach="guard:g", ads="dave2", detector="vae", anomaly="all",
...                   threshold=4, auc_prc=1.0, precision=None, tpr=0.0, fpr=0.0, tp=0, fp=0,
...                   tn=2, fn=4, failing_runs=1, survivor_runs=0, nominal_runs=1)
>>> print(threshold_free_lines([row])[0])  # doctest: +ELLIPSIS
  - guard:g on dave2/vae: AUC-PRC 1.000 at TPR 0.000 (θ = level 4, its stop level; ...
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from .report_plots import detector_note, trace_plot_name, ttm_series
from .report_tables import format_cell as _cell
from .report_traces import GuardedTrace
from .results import CampaignResults, OutcomeRow, PredictionRow, PreventionRow, SurvivalRow

__all__ = ["summary_lines", "threshold_free_lines", "onset_gap_lines"]

#: A row's AUC-PRC over all misbehaviours and over first ones differ "much" from this gap on.
ONSET_GAP = 0.2


def _who(row: Any) -> str:
    return f"{row.ads}/{row.detector}" if row.detector else row.ads


def _join(names: Iterable[str]) -> str:
    names = list(names)
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _count(n: int, what: str) -> str:
    """``n`` and ``what``, plural unless one.

    >>> _count(1, "run"), _count(3, "run")
    ('1 run', '3 runs')
    """
    return f"{n} {what}" if n == 1 else f"{n} {what}s"


def _grouped(rows: Sequence[Any], key: Callable[[Any], Any]) -> dict[Any, list[Any]]:
    """``rows`` by ``key`` (first seen first)."""
    groups: dict[Any, list[Any]] = {}
    for row in rows:
        groups.setdefault(key(row), []).append(row)
    return groups


def _best(rows: Sequence[Any], field: str) -> str:
    """The approaches with the highest ``field`` (ties named together), or ``""``."""
    scored = [(round(getattr(r, field), 3), r) for r in rows if getattr(r, field) is not None]
    if not scored:
        return ""
    top = max(v for v, _ in scored)
    return f"{_join(r.approach for v, r in scored if v == top)} ({_cell(top)})"


def _runs_lines(results: CampaignResults) -> list[str]:
    rows = [r for r in results.survival if r.anomaly == "all"]
    per_ads = {r.ads: r for r in rows}
    if not per_ads:
        return []
    meta = results.meta
    parts = [
        f"{ads}: {_count(r.failing_runs + r.survivor_runs, 'anomalous run')} "
        f"({r.failing_runs} misbehaved unguarded, {r.survivor_runs} survived) and "
        f"{_count(r.nominal_runs, 'nominal run')}"
        for ads, r in per_ads.items()
    ]
    return [
        f"- **Runs.** {'; '.join(parts)} (test tracks {list(meta.test_tracks)}, anomalies "
        f"{', '.join(meta.anomalies)}). Every rate below is a count over these runs' windows: "
        "with few windows one window more or less moves a rate a long way, so read the counts "
        "(`tp`, `fp`, `tn`, `fn`) beside the rates."
    ]


def _table4_lines(table4: Sequence[PredictionRow], far: float) -> list[str]:
    if not table4:
        return []
    parts = []
    for ads, rows in _grouped(table4, lambda r: r.ads).items():
        at = "; ".join(f"{r.approach}/{r.detector} {_cell(r.tpr)} / {_cell(r.fpr)}" for r in rows)
        windows = f"{rows[0].tp + rows[0].fn} anomaly and {rows[0].fp + rows[0].tn} normal windows"
        parts.append(
            f"{ads}: best AUC-PRC {_best(rows, 'auc_prc')}; TPR / FPR at θ {at} ({windows})"
        )
    pairs = {(r.tpr, r.fpr) for r in table4}
    same = (
        f" Every row has TPR {_cell(table4[0].tpr)} and FPR {_cell(table4[0].fpr)}: at θ the "
        "approaches cannot be told apart here: compare their AUC-PRC and the survival-aware rows "
        "instead."
        if len(table4) > 1 and len(pairs) == 1
        else ""
    )
    return [
        "- **Table 4** (does each approach's score rise before a misbehaviour? window protocol, "
        f"runs the ADS survives left out): {'. '.join(parts)}. AUC-PRC needs no threshold (it "
        "ranks the windows by their highest score); TPR and FPR are at θ, the cut placed at "
        f"FAR {far:g} on nominal frames.{same}"
    ]


def _per_ads(rows: Sequence[SurvivalRow], cell: Callable[[SurvivalRow], str]) -> list[str]:
    """One nested bullet per ADS listing ``cell`` of each of its rows."""
    lines = []
    for ads, group in _grouped(rows, lambda r: r.ads).items():
        names = [r.approach for r in group]
        parts = [
            f"{r.approach}{f' ({r.detector})' if names.count(r.approach) > 1 else ''} {cell(r)}"
            for r in group
        ]
        lines.append(f"    - {ads}: {', '.join(parts)}")
    return lines


def onset_gap_lines(rows: Sequence[SurvivalRow]) -> list[str]:
    """The survival rows whose AUC-PRC over all misbehaviours and over first ones differ by
    :data:`ONSET_GAP` or more, largest gap first, and why they can.

    >>> from deepguard.testbed.results import SurvivalRow
    >>> row = SurvivalRow(approach="tlc", ads="dave2", detector="", anomaly="all", threshold=1,
    ...                   auc_prc=0.918, precision=0.5, tpr=1.0, fpr=0.1, tp=2, fp=2, tn=18,
    ...                   fn=0, failing_runs=2, survivor_runs=3, nominal_runs=1,
    ...                   first_onset_auc_prc=0.188, first_onset_tpr=0.5)
    >>> onset_gap_lines([row])[1]
    '    - dave2: tlc 0.918 → 0.188'
    """

    def gap(r: SurvivalRow) -> float:
        if r.auc_prc is None or r.first_onset_auc_prc is None:
            return 0.0
        return abs(r.auc_prc - r.first_onset_auc_prc)

    order = list(dict.fromkeys(r.ads for r in rows))
    gaps = sorted(
        (r for r in rows if gap(r) >= ONSET_GAP), key=lambda r: (order.index(r.ads), -gap(r))
    )
    if not gaps:
        return []
    return [
        "  - Over all misbehaviours against first ones (`auc_prc` → `first_onset_auc_prc`), "
        f"the rows that differ by {ONSET_GAP:g} or more:",
        *_per_ads(gaps, lambda r: f"{_cell(r.auc_prc)} → {_cell(r.first_onset_auc_prc)}"),
        "  - Why they differ: `auc_prc` takes *every* misbehaviour as a positive. A run restarts "
        "after each misbehaviour and may fail again and again while the anomaly lasts, so a run "
        "that keeps failing weighs as several runs, and a score that is high once the car is "
        "already in trouble predicts those repeats well. `first_onset_auc_prc` takes only each "
        "failing run's first misbehaviour, the one a guard has to see coming: a row much better "
        "over all misbehaviours than over first ones predicts the repeats, not the onset.",
    ]


def threshold_free_lines(
    rows: Sequence[SurvivalRow], levels: Mapping[str, tuple[str, ...]] | None = None
) -> list[str]:
    """The survival rows that catch no anomaly window at θ (TPR 0) while their AUC-PRC is
    defined, and why both can hold; ``levels``: a guard's level names by spec name (to name
    its stop level)."""
    missed = [r for r in rows if r.tp == 0 and r.auc_prc is not None]
    if not missed:
        return []
    lines = []
    for r in missed:
        guard = r.approach.startswith("guard:")
        names = (levels or {}).get(r.approach.removeprefix("guard:"), ())
        stop = int(r.threshold) - 1
        named = f" ({names[stop]})" if guard and 0 <= stop < len(names) else ""
        theta = (
            f"θ = level {r.threshold:g}, its stop level{named}"
            if guard
            else f"θ = {_cell(r.threshold)}"
        )
        alarms = (
            "no window alarmed at all" if r.fp == 0 else f"alarms in {r.fp} normal windows only"
        )
        lines.append(
            f"  - {r.approach} on {_who(r)}: AUC-PRC {_cell(r.auc_prc)} at TPR {_cell(r.tpr)} "
            f"({theta}; {alarms})."
        )
    return lines + [
        "  - Why: no anomaly window's score reached θ, so the row raised no alarm before any "
        "misbehaviour (precision – when nothing alarmed). AUC-PRC does not use θ: it sweeps "
        "every threshold and says how well the score *ranks* the failing windows above the "
        "others. A guard's score is the level its open-loop replay reached along the unguarded "
        "run (0 NOMINAL, then its levels in order) and its θ is its stop level: a high AUC-PRC "
        "at TPR 0 means that it raised lower levels (warnings, slowing) before the "
        "misbehaviours, and more there than elsewhere, but never a stop."
    ]


def _false_alarm_lines(rows: Sequence[SurvivalRow], far: float) -> list[str]:
    noisy = [r for r in rows if r.fpr is not None and r.fpr >= max(0.25, 5 * far)]
    if not noisy:
        return []
    order = list(dict.fromkeys(r.ads for r in rows))
    noisy.sort(key=lambda r: (order.index(r.ads), -(r.fpr or 0.0)))
    return [
        f"  - FPR far above the FAR {far:g} the cuts were placed at (false alarms / normal "
        "windows in brackets). A cut is placed on single nominal steps, but a window alarms "
        "when its highest step crosses it, and the windows of runs the ADS survives count as "
        "negatives too:",
        *_per_ads(noisy, lambda r: f"{_cell(r.fpr)} ({r.fp}/{r.fp + r.tn})"),
    ]


def _survival_lines(
    survival: Sequence[SurvivalRow], far: float, levels: Mapping[str, tuple[str, ...]]
) -> list[str]:
    rows = [r for r in survival if r.anomaly == "all"]
    if not rows:
        return []
    parts = [
        f"{ads}: over all misbehaviours {_best(g, 'auc_prc')}, over first misbehaviours "
        f"{_best(g, 'first_onset_auc_prc') or '–'}"
        for ads, g in _grouped(rows, lambda r: r.ads).items()
    ]
    return [
        "- **Survival-aware prediction** (as Table 4, but an alarm in a run the ADS survives is a "
        "false alarm; single signals and guards too; a guard alarms at its stop level): best "
        f"AUC-PRC on {'; '.join(parts)}.",
        *onset_gap_lines(rows),
        *threshold_free_lines(rows, levels),
        *_false_alarm_lines(rows, far),
    ]


def _prevention_lines(table5: Sequence[PreventionRow]) -> list[str]:
    rows = [r for r in table5 if r.anomaly == "all"]
    if not rows:
        return []
    parts = [
        f"{r.spec or 'the guard'} on {_who(r)}: of {r.misbehaviours} unguarded misbehaviours it "
        f"predicted {_cell(r.predicted_pct)}% and prevented {_cell(r.prevented_of_all_pct)}% "
        f"({_cell(r.prevented_on_road_pct)}% with the car kept on the road, "
        f"{_cell(r.prevented_by_handover_pct)}% by hand-over); "
        f"{_cell(r.nominal_warnings_per_km)} nominal warnings per km"
        for r in rows
    ]
    lines = [
        "- **Table 5** (the guarded runs against the same runs unguarded): "
        + "; ".join(parts)
        + "."
    ]
    late = [
        r.spec or "the guard"
        for r in rows
        if r.predicted_pct is not None
        and r.prevented_of_all_pct is not None
        and r.predicted_pct - r.prevented_of_all_pct >= 25
    ]
    if late:
        lines.append(
            f"  - {_join(dict.fromkeys(late))} predicted far more than it prevented: a "
            "misbehaviour is *predicted* when the guard's replay left NOMINAL before it (a "
            "warning is enough), *prevented* only when the guarded run did not misbehave; a guard "
            "whose levels below the stop only warn or slow predicts without preventing."
        )
    survivors = sum(r.survivors or 0 for r in rows)
    lines.append(
        "  - No anomalous run survived unguarded, so the needless-stop columns are undefined (–)."
        if survivors == 0
        else "  - Needless stops (a guard stop in a run the ADS survives unguarded): "
        + "; ".join(
            f"{r.spec or 'the guard'} on {_who(r)} {_cell(r.needless_stop_pct)}% of "
            f"{r.survivors} survivors"
            + (f" ({_cell(r.needless_stop_clear_pct)}% without near misses)")
            for r in rows
        )
        + "."
    )
    return lines


def _outcome_lines(outcome: Sequence[OutcomeRow]) -> list[str]:
    if not outcome:
        return []
    above = sum(r.survived_above_top_band for r in outcome)
    failing = [
        r
        for r in outcome
        if r.misbehaved_max_before is not None and r.misbehaved_max_before >= r.top_band
    ]
    return [
        f"- **DeepGuard's score by outcome**: in {len(failing)} of {len(outcome)} ADS × detector "
        "× anomaly rows the median failing run scored above the top band before it failed; "
        f"{above} surviving runs scored above it (each a stop the guard makes needlessly)."
    ]


def _trace_line(ads: str, key: str, trace: GuardedTrace) -> str:
    signals = "; ".join(
        f"{s.name} (cuts {', '.join(f'{b} {_cell(c)}' for b, c in zip(s.bands, s.cuts))}; "
        f"peak {_cell(s.top)}, band {s.top_band})"
        for s in trace.panels
    )
    labels = trace.level_labels
    top = min(max(trace.level, default=0), len(labels) - 1)
    reached = (
        f"{labels[top]} (the top level)"
        if top == len(labels) - 1
        else f"{labels[top]}, never {labels[-1]}"
    )
    manual = "; then the human drove" if "manual" in trace.mode else ""
    n = len(trace.misbehaviours)
    return (
        f"  - `{trace_plot_name(ads, key)}`: {trace.spec or 'the guard'} guarding {ads}"
        + detector_note(trace)
        + f", run {trace.run or 'the first anomalous run'}: one panel per signal it reads, "
        f"each with its own cut points — {signals}. Background: its level "
        f"({_join(labels)}); highest level reached: {reached}{manual}; "
        + (f"{_count(n, 'misbehaviour step')} (dotted)." if n else "no misbehaviour.")
    )


def _figure_lines(
    results: CampaignResults, traces: Mapping[tuple[str, str], GuardedTrace]
) -> list[str]:
    lines = [_trace_line(ads, key, t) for (ads, key), t in traces.items()]
    if results.table4:
        pairs = {(r.tpr, r.fpr) for r in results.table4}
        same = (
            " (its rows are all equal, and it says so)"
            if len(pairs) == 1 and len(results.table4) > 1
            else ""
        )
        lines.append(
            "  - `tpr-fpr.png`: TPR and FPR at θ per approach, Table 4's"
            + (" (top)" if results.survival else "")
            + same
            + (" and the survival-aware rows (bottom)" if results.survival else "")
            + "."
        )
    if results.ttm:
        times = sorted({r.ttm_seconds for r in results.ttm})
        twins = [k for k in ttm_series(results.ttm) if "(same as" in k]
        undefined = sorted({r.ttm_seconds for r in results.ttm if r.auc_prc is None})
        lines.append(
            f"  - `auc-prc-ttm.png`: AUC-PRC and TPR when the anomaly window ends "
            f"{times[0]:g} to {times[-1]:g} s before the misbehaviour, every approach shifted a "
            "little along the time axis"
            + (f"; equal lines are marked in the legend ({len(twins)} here)" if twins else "")
            + (
                f"; undefined (null) at {', '.join(f'{t:g}' for t in undefined)} s for some "
                "row: no anomaly window fits that long before a misbehaviour"
                if undefined
                else ""
            )
            + "."
        )
    return ["- **Figures** (at the end):", *lines] if lines else []


def summary_lines(
    results: CampaignResults, traces: Mapping[tuple[str, str], GuardedTrace]
) -> list[str]:
    """The ``## Summary`` section: one bullet per table and figure of the report, from the
    results' own numbers, with the surprising rows explained."""
    far = results.meta.threshold_far
    levels = {t.spec: t.level_names for t in traces.values() if t.spec and t.level_names}
    return [
        "## Summary",
        "",
        "What each table and figure below shows, from this run's own numbers.",
        "",
        *_runs_lines(results),
        *_table4_lines(results.table4, far),
        *_survival_lines(results.survival, far, levels),
        *_prevention_lines(results.table5),
        *_outcome_lines(results.score_by_outcome),
        *_figure_lines(results, traces),
        "",
    ]
