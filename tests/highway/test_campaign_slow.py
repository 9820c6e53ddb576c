"""A tiny highway campaign end to end (slow: it trains, drives and scores; `pytest -m slow`)."""

from __future__ import annotations

import pytest

from deepguard.testbed.anomalies import Ramp
from deepguard.testbed.highway.config import HighwayCampaign
from deepguard.testbed.highway.results import HighwayResults

from .conftest import PAPER, TRAFFIC


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::UserWarning")
def test_tiny_campaign_writes_every_table(tmp_path) -> None:
    from deepguard.testbed.highway.campaign import run_highway_campaign

    cfg = HighwayCampaign(
        environment="highway",
        name="tiny",
        train_seeds=(1, 2, 3),
        collect_steps=40,
        ads_epochs=2,
        detector_epochs=2,
        calibration_seeds=(500, 501),
        test_seeds=(1000, 1001),
        steps=40,
        anomalies=[{"kind": "cutin"}, {"kind": "fog"}],
        ramp=Ramp(start=5, duration=10),
        guards=(str(TRAFFIC), str(PAPER)),
        loop_ratio_steps=20,
        loop_ratio_pairs=1,
    )
    out = tmp_path / "out"
    results = run_highway_campaign(cfg, out, tmp_path / "cache", progress=False)
    again = HighwayResults.read(out / "results.json")
    assert again == results
    assert {r.spec for r in results.table5} == {"highway-traffic", "highway-paper"}
    assert {r.approach for r in results.table4} >= {"DeepGuard", "SelfOracle"}
    assert results.loop_ratio[0].ratio > 0 and results.collisions
    assert "## Table 5" in (out / "report.md").read_text()
    # a second run reads every artifact from the cache
    assert (
        run_highway_campaign(cfg, out, tmp_path / "cache", progress=False).meta.stage_seconds.get(
            "collect"
        )
        is None
    )
