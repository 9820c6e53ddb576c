"""``report.md`` of a highway campaign: the headline (collisions prevented, needless stops,
loop ratio), Table 4, Table 5 (every misbehaviour, then collisions only), the collision count
per run, survival-aware prediction, the survivors, and how the results were made. The tables
use the CarRacing report's columns and cell format (:mod:`deepguard.testbed.report_tables`).
"""

from __future__ import annotations

from pathlib import Path

from deepguard.testbed.report import OUTCOME_COLUMNS, T4_COLUMNS
from deepguard.testbed.report_tables import (
    SURVIVAL_COLUMNS,
    SURVIVOR_COLUMNS,
    T5_ANOMALY_COLUMNS,
    T5_COLUMNS,
    format_cell,
    markdown_table,
    survival_by_anomaly,
)

from .results import HighwayResults

__all__ = ["COLLISION_COLUMNS", "headline", "write_report"]

COLLISION_COLUMNS = (
    "spec",
    "anomaly",
    "runs",
    "unguarded_collision_runs",
    "guarded_collision_runs",
    "prevented_runs",
    "new_collision_runs",
    "prevented_pct",
    "survivors",
    "needless_stop_runs",
    "needless_stop_pct",
)
LOOP_COLUMNS = ("spec", "pairs", "steps", "unguarded_steps_per_s", "guarded_steps_per_s", "ratio")


def headline(results: HighwayResults) -> list[str]:
    """One line per guard: collisions prevented (per run), needless stops of the survivors,
    and the loop ratio."""
    lines = []
    ratio = {r.spec: r for r in results.loop_ratio}
    for row in results.collisions:
        if row.anomaly != "all":
            continue
        t5 = next(r for r in results.table5 if r.spec == row.spec and r.anomaly == "all")
        text = (
            f"- **{row.spec}**: collisions prevented in {row.prevented_runs} of the "
            f"{row.unguarded_collision_runs} anomalous runs that collide unguarded "
            f"({format_cell(row.prevented_pct)} %), {row.new_collision_runs} new; needless "
            f"stops in {row.needless_stop_runs} of the {row.survivors} anomalous runs the ADS "
            f"survives ({format_cell(row.needless_stop_pct)} %); every misbehaviour (SR1 or "
            f"SR2, Table 5 windows): {format_cell(t5.prevented_of_all_pct)} % prevented of "
            f"{t5.misbehaviours}"
        )
        if row.spec in ratio:
            r = ratio[row.spec]
            text += f"; loop ratio guarded/unguarded {r.ratio:.3f} (pairs {list(r.ratios)})"
        lines.append(text + ".")
    return lines


def write_report(results: HighwayResults, path: Path) -> Path:
    """Write ``report.md`` for ``results``; returns the path."""
    m = results.meta
    overall = [r for r in results.survival if r.anomaly == "all"]
    labels = tuple(dict.fromkeys(r.anomaly for r in results.survival if r.anomaly != "all"))
    lines = [
        f"# Highway campaign `{m.campaign}` ({m.env_id}, highway-env {m.versions['highway-env']})",
        "",
        f"ADS `cnn` (camera + radar, behaviour cloning on seeds {m.train_seeds[0]}–"
        f"{m.train_seeds[-1]}); calibration seeds {list(m.calibration_seeds)}; unseen test "
        f"seeds {list(m.test_seeds)}; anomalies {', '.join(m.anomalies)}; {m.steps} steps at "
        f"{m.fps:g} Hz per run. {m.seconds:.0f} s on {m.machine}.",
        "",
        "## Headline",
        "",
        *headline(results),
        "",
        "## Collisions per run",
        "",
        "A run counts once: collided unguarded, collided guarded (at any time), spared, new. "
        "Needless stops: the anomalous runs without any misbehaviour unguarded whose guarded "
        "run has a guard stop (braked to rest, disengaged, handed over).",
        "",
        markdown_table(results.collisions, COLLISION_COLUMNS),
        "",
        "## Table 4 — prediction (window protocol, unguarded runs)",
        "",
        markdown_table(results.table4, T4_COLUMNS),
        "",
        "## Table 5 — prevention, every misbehaviour (SR1 lane keeping or SR2 collision)",
        "",
        markdown_table([r for r in results.table5 if r.anomaly == "all"], T5_COLUMNS),
        "",
        "Per anomaly:",
        "",
        markdown_table([r for r in results.table5 if r.anomaly != "all"], T5_ANOMALY_COLUMNS),
        "",
        "## Table 5 — collisions only (SR2)",
        "",
        markdown_table([r for r in results.table5_collisions if r.anomaly == "all"], T5_COLUMNS),
        "",
        "## Survival-aware prediction",
        "",
        "Negatives: the normal windows of the nominal runs and of the anomalous runs the ADS "
        "survives. A signal alone has θ at its FAR cut on the nominal calibration drives; a "
        "guard (`guard:<spec>`) is replayed open loop along the unguarded run, θ its stop level.",
        "",
        markdown_table(overall, SURVIVAL_COLUMNS),
        "",
        markdown_table(survival_by_anomaly(results.survival), ("approach", *labels)),
        "",
        "## Survivors of finite runs",
        "",
        markdown_table(results.survivors, SURVIVOR_COLUMNS),
        "",
        "## DeepGuard's score by outcome",
        "",
        markdown_table(results.score_by_outcome, OUTCOME_COLUMNS),
        "",
        "## Loop ratio",
        "",
        markdown_table(results.loop_ratio, LOOP_COLUMNS),
        "",
        "## How it was made",
        "",
        f"- stage seconds: {m.stage_seconds}",
        f"- guards: {m.guards}",
        f"- signal cuts: {m.signal_cuts}",
        f"- near miss: |lateral offset| ≥ {m.near_miss_offset} m unguarded",
        f"- versions: {m.versions}",
        "",
    ]
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
