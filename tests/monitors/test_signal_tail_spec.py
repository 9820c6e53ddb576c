"""A spec signal's ``tail`` (issue 22 item 2): how its false-alarm-rate cuts are placed."""

from __future__ import annotations

import numpy as np
import pytest

from deepguard.monitors.signal_calibration import calibrate_bands
from deepguard.specs import SpecError, load_spec, shipped_spec_path
from deepguard.specs.core import Signal

CUTS = {"B1": 0.01, "B2": 0.003, "B3": 0.001}


def test_the_default_tail_leaves_every_shipped_spec_as_it_was() -> None:
    for name in ("deepguard-aware", "deepguard-calibrated"):
        spec = load_spec(shipped_spec_path(name))
        assert all("tail" not in s.model_dump() for s in spec.signals.values())
        assert all(s.tail == "gamma" for s in spec.signals.values())


def test_a_heavy_tail_is_placed_where_the_data_says() -> None:
    """On |t(3)| scores the Gamma puts the FAR 0.001 cut far below the data's 99.9th
    percentile; the POT and empirical tails put it near it."""
    scores = np.abs(np.random.default_rng(0).standard_t(3, 20_000))
    held_out = np.abs(np.random.default_rng(1).standard_t(3, 200_000))
    rates = {}
    for tail in ("gamma", "pot", "empirical"):
        bands, cal = calibrate_bands(scores, Signal(scale="far", cuts=CUTS, tail=tail))
        assert cal.tail == tail
        rates[tail] = float(np.mean(held_out >= bands.cuts[-1]))
    assert rates["gamma"] > 3 * 0.001  # the Gamma's "0.001" alarms several times as often
    assert 0.0005 < rates["pot"] < 0.002 and 0.0005 < rates["empirical"] < 0.002


def test_a_tail_on_absolute_cuts_is_refused_with_its_line(tmp_path) -> None:
    with pytest.raises(ValueError, match="tail 'pot' places false-alarm-rate cuts"):
        Signal(cuts={"B1": 1.0}, tail="pot")
    text = (
        shipped_spec_path("deepguard-aware")
        .read_text()
        .replace("cte: {scale: far,", "cte: {scale: error, tail: pot,")
        .replace("B1: 0.01, B2: 0.003, B3: 0.001", "B1: 1.0, B2: 1.5, B3: 2.0")
    )
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(SpecError) as info:
        load_spec(path)
    assert "signals.cte" in str(info.value) and "bad.yaml:" in str(info.value)


def test_a_tail_on_the_camera_signal_is_refused_not_ignored() -> None:
    from deepguard.testbed.errors import TestbedError
    from deepguard.testbed.guard_builder import banded_camera

    signal = Signal(scale="far", cuts={"B1": 0.05}, tail="pot")
    with pytest.raises(TestbedError, match="not available for the camera monitor"):
        banded_camera(object(), signal)
