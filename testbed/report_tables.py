"""The markdown tables of ``report.md`` (:mod:`.report` writes the file and its plots): the
cell format, Table 5's columns, and the sections about survival — survival-aware prediction,
prevention per guard spec and anomaly, and how a survivor of a finite run is decided.

Each section is a list of lines, empty when the results have no such rows (a results file of
an earlier version).

>>> from deepguard.testbed.results import SurvivorRow
>>> row = SurvivorRow(ads="dave2", anomaly="fog@1", runs=4, survived=3, exposure_steps=500,
...                   onsets_after_full=1, latest_onset_after_full=120, stable=True)
>>> print(markdown_table([row], ("anomaly", "survived", "stable")))
| anomaly | survived | stable |
|---|---|---|
| fog@1 | 3 | True |
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from pydantic import BaseModel

from .results import CampaignResults, PreventionRow, SurvivalRow

#: Table 5: one line per guard spec × ADS × detector, over all anomalies.
T5_COLUMNS = (
    "spec",
    "ads",
    "detector",
    "misbehaviours",
    "predicted_pct",
    "prevented_pct",
    "prevented_of_all_pct",
    "prevented_on_road_pct",
    "prevented_by_handover_pct",
    "not_prevented_pct",
    "survivors",
    "near_miss_survivors",
    "needless_stop_pct",
    "needless_stop_clear_pct",
    "needless_edit_pct",
    "nominal_warnings_per_km",
    "nominal_edits_per_km",
    "autonomous_distance_share",
    "edits_without_cause",
)
#: Table 5 per anomaly: what the guard prevented and what it cost, one anomaly at a time.
T5_ANOMALY_COLUMNS = (
    "spec",
    "ads",
    "detector",
    "anomaly",
    "misbehaviours",
    "prevented_of_all_pct",
    "prevented_on_road_pct",
    "survivors",
    "near_miss_survivors",
    "needless_stop_pct",
    "needless_stop_clear_pct",
    "autonomous_distance_share",
)
#: Survival-aware prediction over all anomalies.
SURVIVAL_COLUMNS = (
    "approach",
    "ads",
    "detector",
    "auc_prc",
    "precision",
    "tpr",
    "fpr",
    "first_onset_auc_prc",
    "first_onset_tpr",
    "failing_runs",
    "survivor_runs",
    "nominal_runs",
)
#: How a survivor is decided, per ADS × anomaly.
SURVIVOR_COLUMNS = (
    "ads",
    "anomaly",
    "runs",
    "survived",
    "exposure_steps",
    "onsets_after_full",
    "latest_onset_after_full",
    "stable",
)


def format_cell(value: Any) -> str:
    """A table cell: ``–`` for an undefined value, 3 decimals (3 significant digits below 0.1).

    >>> format_cell(None), format_cell(0.5), format_cell(0.00681), format_cell("fog@1")
    ('–', '0.500', '0.00681', 'fog@1')
    """
    if value is None:
        return "–"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "–"
        # scores (reconstruction errors) are small: keep 3 significant digits for them
        return f"{value:.3g}" if 0 < abs(value) < 0.1 else f"{value:.3f}"
    return str(value)


def markdown_table(rows: Sequence[BaseModel | Mapping[str, Any]], columns: tuple[str, ...]) -> str:
    """A GitHub-flavoured markdown table of ``rows`` (result rows, or plain mappings).

    >>> print(markdown_table([{"a": 1, "b": 0.5, "c": 0.00681}], ("a", "b", "c")))
    | a | b | c |
    |---|---|---|
    | 1 | 0.500 | 0.00681 |
    """
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for row in rows:
        values = row.model_dump() if isinstance(row, BaseModel) else row
        lines.append("| " + " | ".join(format_cell(values.get(c, "")) for c in columns) + " |")
    return "\n".join(lines)


def survival_by_anomaly(rows: Sequence[SurvivalRow]) -> list[dict[str, str]]:
    """The per-anomaly survival rows, compact: one line per approach × ADS × detector, one
    column per anomaly label holding ``AUC-PRC / FPR``.

    >>> row = SurvivalRow(approach="cte", ads="dave2", detector="", anomaly="fog@1",
    ...                   threshold=1.6, auc_prc=0.75, precision=1.0, tpr=1.0, fpr=0.05, tp=3,
    ...                   fp=1, tn=19, fn=0, failing_runs=3, survivor_runs=1, nominal_runs=1)
    >>> survival_by_anomaly([row])
    [{'approach': 'cte', 'ads': 'dave2', 'detector': '', 'fog@1': '0.750 / 0.05'}]
    """
    lines: dict[tuple[str, str, str], dict[str, str]] = {}
    for r in rows:
        if r.anomaly == "all":
            continue
        line = lines.setdefault(
            (r.approach, r.ads, r.detector),
            {"approach": r.approach, "ads": r.ads, "detector": r.detector},
        )
        line[r.anomaly] = f"{format_cell(r.auc_prc)} / {format_cell(r.fpr)}"
    return list(lines.values())


def survival_lines(results: CampaignResults) -> list[str]:
    """The survival-aware prediction section: over all anomalies, then per anomaly."""
    overall = [r for r in results.survival if r.anomaly == "all"]
    if not overall:
        return []
    per_anomaly = survival_by_anomaly(results.survival)
    labels = tuple(dict.fromkeys(r.anomaly for r in results.survival if r.anomaly != "all"))
    lines = [
        "## Survival-aware prediction",
        "",
        "Positives: the anomaly windows before each misbehaviour of the anomalous runs that "
        "misbehave (unguarded). Negatives: the normal windows of the nominal runs *and* of the "
        "anomalous runs the unguarded ADS survives — an alarm in a survivor is a false alarm "
        "here, while Table 4 ignores survivors. Same window protocol and θ as Table 4. "
        "`first_onset_*`: the same with only each failing run's first misbehaviour as a "
        "positive. A single signal's row has θ at its own FAR cut; a guard's row "
        "(`guard:<spec>`) scores each window by the level its open-loop replay reached, and its "
        "θ is its stop level.",
        "",
        markdown_table(overall, SURVIVAL_COLUMNS),
        "",
    ]
    if per_anomaly:
        lines += [
            "Per anomaly (that anomaly's failing and surviving runs, every nominal run), "
            "AUC-PRC / FPR; the full rows are in results.json (`survival`):",
            "",
            markdown_table(per_anomaly, ("approach", "ads", "detector", *labels)),
            "",
        ]
    return lines


def prevention_lines(results: CampaignResults) -> list[str]:
    """Table 5 (one line per guard spec × ADS × detector) and its per-anomaly rows."""
    overall = [r for r in results.table5 if r.anomaly == "all"]
    per_anomaly = [r for r in results.table5 if r.anomaly != "all"]
    lines = [markdown_table(overall, T5_COLUMNS), "", *_prevention_legend(results.table5)]
    if per_anomaly:
        lines += [
            "### Table 5 per anomaly",
            "",
            markdown_table(per_anomaly, T5_ANOMALY_COLUMNS),
            "",
        ]
    return lines


def _prevention_legend(rows: Sequence[PreventionRow]) -> list[str]:
    if not rows:
        return []
    return [
        "`prevented_pct` and its split count the misbehaviours the guard predicted (its replay "
        "along the unguarded run left level 0); "
        "`prevented_of_all_pct` every prevented misbehaviour over all of them. A *guard stop*: "
        "a step in mode DISENGAGED/MANUAL, a hand-over, or the guard braking with the car at "
        "the spec's stop speed. `needless_stop_pct`: survivors (anomalous runs the unguarded "
        "ADS survives) whose guarded run has a guard stop; `needless_stop_clear_pct` the same "
        "without the near misses; `needless_edit_pct`: survivors slowed or stopped (level ≥ "
        "2). `autonomous_distance_share`: over the survivors, distance driven by the ADS in "
        "mode auto (guarded) / distance driven unguarded. Nominal warnings and edits are "
        "episodes per nominal km.",
        "",
    ]


def survivor_lines(results: CampaignResults) -> list[str]:
    """The section saying how a survivor of a finite run is decided, and near misses."""
    if not results.survivors:
        return []
    cte = results.meta.near_miss_cte
    near = f"reaches {cte:g} m" if cte is not None else "reaches the campaign's near-miss threshold"
    return [
        "### Survivors of finite runs",
        "",
        "An anomalous run is a survivor when its unguarded run has no misbehaviour. The ramp "
        "reaches full intensity `exposure_steps` before the run ends; among the failing runs, "
        "`latest_onset_after_full` is the longest the ADS drove at full intensity before its "
        "first misbehaviour. A survivor is taken to keep surviving (`stable`) when the exposure "
        "is at least twice that (or no run failed at full intensity). A survivor is a *near "
        f"miss* when the largest |cross-track error| of its unguarded run {near}; near misses "
        "count as survivors in `needless_stop_pct` and are left out of "
        "`needless_stop_clear_pct`.",
        "",
        markdown_table(results.survivors, SURVIVOR_COLUMNS),
        "",
    ]
