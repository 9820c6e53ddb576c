"""One call calibrates every signal of a spec (``calibrate_guard``), and an enforcer stepped
with raw scores of a signal it has no cut points for says so (issue 24, item 2)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from deepguard.enforcer import Enforcer, compile_spec
from deepguard.monitors import calibrate_guard
from deepguard.specs import CalibrationError, load_spec, shipped_spec_path
from deepguard.specs.errors import DeepGuardWarning

AWARE = load_spec(shipped_spec_path("deepguard-aware"))
TWO_SIGNALS = load_spec(Path(__file__).resolve().parents[2] / "examples/specs/v2-two-signals.yaml")
RNG = np.random.default_rng(7)
NOMINAL = {"novelty": RNG.gamma(9.0, 0.002, 20_000), "cte": RNG.gamma(2.0, 0.3, 20_000)}


def test_one_call_gives_the_enforcer_every_signals_cut_points() -> None:
    calibration = calibrate_guard(AWARE, NOMINAL)
    assert set(calibration.bands) == set(AWARE.signals) == set(calibration.signals)
    for name, bands in calibration.bands.items():
        assert bands.zones == AWARE.signals[name].zones
        # each cut is placed at its false-alarm rate on the nominal scores
        declared = tuple(AWARE.signals[name].cuts.values())
        assert calibration.signals[name].empirical_far == pytest.approx(declared, rel=0.25)
    enforcer = Enforcer(compile_spec(AWARE), bands=calibration.bands)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning: every signal has its cut points
        calm = [enforcer.step({"novelty": 0.01, "cte": 0.3}, (0.0, 0.5, 0.0), 10.0) for _ in "ab"]
    assert not any(d.fault for d in calm) and enforcer.state == "NOMINAL"
    high = calibration.bands["cte"].cuts[-1] + 1.0
    assert enforcer.step({"novelty": 0.01, "cte": high}, (0.0, 0.5, 0.0), 10.0).intervened


def test_absolute_cuts_resolve_themselves_and_far_cuts_need_their_scores() -> None:
    calibration = calibrate_guard(TWO_SIGNALS, {})
    assert calibration.bands["uncertainty"].cuts == (0.2, 0.35, 0.6) and not calibration.signals
    with pytest.raises(CalibrationError, match="signal 'cte' has cut points on the false-alarm"):
        calibrate_guard(AWARE, {"novelty": NOMINAL["novelty"]})
    with pytest.raises(CalibrationError, match="'speed', which 'deepguard-aware' does not read"):
        calibrate_guard(AWARE, {**NOMINAL, "speed": [1.0] * 100})
    with pytest.raises(CalibrationError, match="signal 'cte': 1 of 20000 nominal scores are not"):
        calibrate_guard(AWARE, {**NOMINAL, "cte": np.r_[NOMINAL["cte"][1:], np.nan]})


def test_raw_scores_without_cut_points_warn_once_per_signal_and_fault() -> None:
    for backend in ("python", "c"):
        enforcer = Enforcer(compile_spec(AWARE), backend=backend)
        with pytest.warns(DeepGuardWarning, match="calibrate_guard") as caught:
            decisions = [
                enforcer.step({"novelty": 0.01, "cte": 0.3}, (0.0, 0.5, 0.0), 10.0)
                for _ in range(5)
            ]
        assert len(caught) == 2  # once for each signal, not every step
        assert all(d.fault and "calibrate_guard" in d.reason for d in decisions)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # band names need no cut points: no warning
            enforcer.reset()
            assert not enforcer.step({"novelty": "N", "cte": "N"}, (0.0, 0.5, 0.0), 10.0).fault
