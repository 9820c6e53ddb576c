"""The frontier (issue 22 item 4): a guard at several operating points, each a spec whose
false-alarm-rate cuts are scaled, driven in the closed loop and reported beside the others."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deepguard.monitors.signal_calibration import calibrate_bands
from deepguard.testbed.config import CampaignConfig, FrontierConfig, quick_demo_config
from deepguard.testbed.errors import TestbedError
from deepguard.testbed.frontier import (
    MAX_SCALED_FAR,
    frontier_curves,
    frontier_points,
    frontier_runs,
    operating_point,
    scaled_signal,
)
from deepguard.testbed.guards import load_guard, load_guards
from deepguard.testbed.report_frontier import FRONTIER_PLOT, frontier_figure, frontier_lines
from deepguard.testbed.results import CampaignResults, FrontierRow, campaign_meta
from deepguard.testbed.runs import campaign_cells

AWARE = load_guard("deepguard-aware")
PAPER = load_guard("deepguard-calibrated")


def test_a_point_scales_every_far_cut_and_keeps_the_proved_automaton() -> None:
    plan = operating_point(AWARE, 0.5)
    assert plan.name == "deepguard-aware@x0.5"
    for name, signal in AWARE.spec.signals.items():
        scaled = plan.spec.signals[name].cuts
        assert scaled == {band: cut * 0.5 for band, cut in signal.cuts.items()}
    assert plan.automaton.sha256() == AWARE.automaton.sha256()
    assert plan.automaton.proof_status() == (True, "")
    assert plan.fingerprint != AWARE.fingerprint  # its cells are its own
    # the spec as written is untouched
    assert load_guard("deepguard-aware").spec == AWARE.spec


def test_error_scale_cuts_stay_as_written(tmp_path: Path) -> None:
    text = Path(AWARE.source).read_text()
    text = text.replace(
        "cte: {scale: far, cuts: {B1: 0.01, B2: 0.003, B3: 0.001},",
        "cte: {scale: error, cuts: {B1: 1.0, B2: 1.5, B3: 2.0},",
    )
    assert "scale: error" in text
    path = tmp_path / "mixed.yaml"
    path.write_text(text)
    plan = operating_point(load_guard(str(path)), 4.0)
    assert plan.spec.signals["cte"].cuts == {"B1": 1.0, "B2": 1.5, "B3": 2.0}
    assert plan.spec.signals["novelty"].cuts == {"B1": 0.2, "B2": 0.04}


def test_points_that_leave_the_far_range_are_refused() -> None:
    with pytest.raises(TestbedError, match="past a false-alarm rate"):
        operating_point(PAPER, 0.6 / 0.05)  # B1 0.05 -> 0.6 > MAX_SCALED_FAR
    assert MAX_SCALED_FAR == 0.5


def test_a_guard_without_far_cuts_has_no_frontier() -> None:
    with pytest.raises(TestbedError, match="no false-alarm-rate cut"):
        operating_point(load_guard("deepguard"), 2.0)  # the paper's absolute-score spec


def test_frontier_config_rules() -> None:
    with pytest.raises(ValueError, match="guard itself"):
        FrontierConfig(points=(0.5, 1.0))
    with pytest.raises(ValueError, match="distinct"):
        FrontierConfig(points=(0.5, 0.5))
    with pytest.raises(ValueError, match="not test tracks"):
        CampaignConfig(frontier=FrontierConfig(tracks=(7,)))
    cfg = quick_demo_config().model_copy(
        update={"frontier": FrontierConfig(points=(2.0,), guards=("nope",))}
    )
    with pytest.raises(TestbedError, match="not guards of the campaign"):
        frontier_points(cfg, load_guards(cfg.guard_refs))


def test_the_points_are_driven_on_the_frontier_tracks_only() -> None:
    cfg = quick_demo_config().model_copy(
        update={
            "test_tracks": (1000, 1001),
            "frontier": FrontierConfig(
                points=(0.5, 2.0), guards=("deepguard-aware",), tracks=(1001,)
            ),
        }
    )
    keys = [c.key for c in campaign_cells(cfg)]
    mine = [k for k in keys if "@x" in k]
    assert sorted({k.split("/")[2] for k in mine}) == ["deepguard-aware@x0.5", "deepguard-aware@x2"]
    assert all(k.endswith("track1001") for k in mine)
    assert len(mine) == 2 * len(frontier_runs(cfg)) == 2 * 2  # nominal + fog on one track
    # the guards themselves still drive every run
    assert sum(k.startswith("guarded/dave2/deepguard-aware/") for k in keys) == len(cfg.runs)


@settings(max_examples=15, deadline=None)
@given(
    st.lists(st.floats(0.05, 8.0), min_size=2, max_size=4, unique=True),
    st.integers(0, 2**16),
)
def test_a_larger_point_never_places_a_cut_higher(points: list[float], seed: int) -> None:
    """The frontier is ordered: on the same nominal scores, a guard at a larger point (more
    false alarms allowed) resolves every cut at or below the smaller point's — it can only act
    earlier."""
    scores = np.random.default_rng(seed).gamma(2.0, 0.3, size=1000)
    resolved = []
    for point in sorted(points):
        signal = scaled_signal(AWARE.spec.signals["cte"], point, "cte")
        resolved.append(calibrate_bands(scores, signal)[0].cuts)
    for low, high in zip(resolved, resolved[1:]):
        assert all(b <= a + 1e-12 for a, b in zip(low, high))


def _row(spec: str, point: float, needless: float | None) -> FrontierRow:
    return FrontierRow(
        spec=spec,
        ads="dave2",
        detector="vae",
        point=point,
        misbehaviours=4,
        survivors=2,
        prevented_pct=75.0,
        prevented_of_all_pct=75.0,
        needless_stop_pct=needless,
        autonomous_distance_share=None if needless is None else 1 - needless / 100,
        nominal_edits_per_km=0.0,
        edits_without_cause=0,
    )


def test_frontier_rows_round_trip_and_are_reported(tmp_path: Path) -> None:
    rows = (_row("g", 2.0, 50.0), _row("g", 1.0, 0.0), _row("g", 0.5, None))
    results = CampaignResults(
        table4=(),
        table5=(),
        ttm=(),
        score_by_outcome=(),
        frontier=rows,
        meta=campaign_meta(quick_demo_config(), 1.0),
    )
    results.write(tmp_path / "results.json")
    assert CampaignResults.read(tmp_path / "results.json") == results
    assert [r.point for r in frontier_curves(rows)[("dave2", "vae", "g")]] == [0.5, 1.0, 2.0]
    lines = "\n".join(frontier_lines(results))
    assert "frontier" in lines and FRONTIER_PLOT in lines
    assert lines.index("| g | dave2 | vae | 0.500") < lines.index("| g | dave2 | vae | 2.000")
    frontier_figure(rows, "test").savefig(tmp_path / FRONTIER_PLOT)  # undefined rates: no crash
    assert (tmp_path / FRONTIER_PLOT).stat().st_size > 0
