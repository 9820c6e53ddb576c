"""The frontier in ``report.md``: each guard's operating points (:mod:`.frontier`) as a table
and as curves per ADS — prevented % against needless stops %, and the autonomous distance kept
against needless stops %.

>>> FRONTIER_PLOT
'frontier.png'
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from .frontier import frontier_curves
from .report_run_plot import pyplot
from .report_tables import markdown_table
from .results import CampaignResults, FrontierRow

#: The file of the frontier plot.
FRONTIER_PLOT = "frontier.png"

FRONTIER_COLUMNS = (
    "spec",
    "ads",
    "detector",
    "point",
    "misbehaviours",
    "prevented_pct",
    "prevented_of_all_pct",
    "survivors",
    "needless_stop_pct",
    "autonomous_distance_share",
    "nominal_edits_per_km",
    "edits_without_cause",
)


def _ordered(rows: Sequence[FrontierRow]) -> list[FrontierRow]:
    return [row for curve in frontier_curves(rows).values() for row in curve]


def frontier_lines(results: CampaignResults) -> list[str]:
    """The frontier's section of ``report.md`` (nothing without frontier rows).

    >>> from deepguard.testbed.results import CampaignResults
    >>> frontier_lines(CampaignResults.model_construct(frontier=()))
    []
    """
    if not results.frontier:
        return []
    points = sorted({row.point for row in results.frontier})
    return [
        "## The trade-off as a frontier (each guard at several operating points)",
        "",
        "Each guard driven again in the closed loop with every false-alarm-rate cut of its spec "
        f"multiplied by the point ({', '.join(f'{p:g}' for p in points)}; 1 is the guard as "
        "written; error-scale cuts stay). The points are fixed before any run, so no anomaly "
        "chooses them. Every figure is Table 5's, over every anomaly of the frontier's runs: "
        "`prevented_pct` of the predicted misbehaviours prevented, `needless_stop_pct` of the "
        "anomalous runs the ADS survives unguarded in which the guard stopped the car, "
        "`autonomous_distance_share` the distance those survivors drove under the ADS against "
        f"unguarded. Plot: `{FRONTIER_PLOT}`.",
        "",
        markdown_table(_ordered(results.frontier), FRONTIER_COLUMNS),
        "",
    ]


def _value(v: float | None) -> float:
    return float("nan") if v is None else float(v)


def frontier_figure(rows: Sequence[FrontierRow], campaign: str = "") -> Any:
    """Per ADS (columns): prevented % over needless stops % (top) and the autonomous distance
    share over needless stops % (bottom), one curve per guard and detector, each point
    labelled with its multiplier; drawn, not saved."""
    plt = pyplot()
    curves = frontier_curves(rows)
    ads_names = list(dict.fromkeys(key[0] for key in curves))
    fig, axes = plt.subplots(2, len(ads_names), figsize=(4.6 * len(ads_names), 7.4), squeeze=False)
    for col, ads in enumerate(ads_names):
        top, bottom = axes[0][col], axes[1][col]
        for (who, detector, spec), curve in curves.items():
            if who != ads:
                continue
            x = [_value(r.needless_stop_pct) for r in curve]
            label = f"{spec} ({detector})"
            for ax, y in (
                (top, [_value(r.prevented_pct) for r in curve]),
                (bottom, [_value(r.autonomous_distance_share) for r in curve]),
            ):
                (line,) = ax.plot(x, y, marker="o", label=label)
                for r, xi, yi in zip(curve, x, y):
                    ax.annotate(
                        f"×{r.point:g}",
                        (xi, yi),
                        textcoords="offset points",
                        xytext=(4, 4),
                        fontsize=7,
                        color=line.get_color(),
                    )
        mine = [r for (who, _, _), curve in curves.items() if who == ads for r in curve]
        none = all(r.needless_stop_pct is None for r in mine)
        top.set_title(f"{ads}" + ("\n(no survivors: needless stops undefined)" if none else ""))
        top.set_ylabel("prevented misbehaviours (%)")
        bottom.set_ylabel("autonomous distance of survivors (share)")
        for ax in (top, bottom):
            ax.set_xlabel("needless stops (% of survivors)")
            ax.set_xlim(-5, 105)
            ax.grid(alpha=0.3)
        top.set_ylim(-5, 105)
        bottom.set_ylim(-0.05, 1.05)
        top.legend(fontsize=7, loc="lower right")
    fig.suptitle(f"{campaign}: frontier (FAR cuts × point)", fontsize=10)
    fig.tight_layout()
    return fig
