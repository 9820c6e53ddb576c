"""The highway campaign file and its dispatch from `deepguard evaluate`."""

from __future__ import annotations

import argparse

import pytest

from deepguard.testbed.errors import TestbedError
from deepguard.testbed.highway.cli import campaign_environment, evaluate_highway
from deepguard.testbed.highway.config import HighwayCampaign, load_highway_campaign

from .conftest import ROOT

SMALL = ROOT / "examples" / "campaigns" / "highway-small.yaml"


def test_the_small_campaign_loads_and_is_dispatched() -> None:
    assert campaign_environment(str(SMALL)) == "highway"
    assert campaign_environment(str(ROOT / "examples" / "campaigns" / "small.yaml")) is None
    cfg = load_highway_campaign(SMALL)
    assert cfg.environment == "highway" and len(cfg.runs) == 5 * (1 + len(cfg.anomalies))


def test_test_seeds_are_unseen() -> None:
    with pytest.raises(ValueError, match="also training"):
        HighwayCampaign(environment="highway", test_seeds=(1, 1000))


def test_bad_campaign_is_one_line_per_problem(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("environment: highway\nsteps: ten\nanomalies: [{kind: hail}]\n")
    with pytest.raises(TestbedError) as caught:
        load_highway_campaign(bad)
    assert "steps" in str(caught.value) and "anomalies.0.kind" in str(caught.value)


def test_evaluate_refuses_options_it_cannot_honour(tmp_path) -> None:
    args = argparse.Namespace(
        executor="ray",
        out=str(tmp_path),
        cache=None,
        guard=[],
        no_progress=True,
        monitor_backend=None,
        unproved=False,
    )
    with pytest.raises(TestbedError, match="ray"):
        evaluate_highway(str(SMALL), args)


def test_a_guard_for_another_frame_rate_is_refused() -> None:
    from deepguard.testbed.highway.guards import load_highway_guard

    with pytest.raises(TestbedError, match="timing.fps"):
        load_highway_guard(str(ROOT / "examples" / "specs" / "v2-two-signals.yaml"))


def test_deepguard_evaluate_hands_a_highway_campaign_over(monkeypatch) -> None:
    import deepguard.testbed.highway.cli as highway_cli
    from deepguard.testbed import cli

    seen = []
    monkeypatch.setattr(highway_cli, "evaluate_highway", lambda path, args: seen.append(path) or 0)
    parser = argparse.ArgumentParser(prog="deepguard")
    cli.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["evaluate", "--campaign", str(SMALL)])
    assert args.func(args) == 0 and seen == [str(SMALL)]
