"""One calibration policy: filter fitted on the nominal errors, FAR bands by the Gamma of the
filtered series at the detector's FAR, whatever the entry point."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest
from monitor_synth import PRE, fog, road_frames

from deepguard.monitors import (
    ARFilter,
    CalibrationError,
    Monitor,
    NoFilter,
    WindowMax,
    calibrate,
    filter_series,
    make_detector,
)
from deepguard.monitors.cli import register
from deepguard.specs import load_spec, shipped_spec_path

CALIBRATED = load_spec(shipped_spec_path("deepguard-calibrated"))


@pytest.fixture(scope="module")
def crossfitted() -> object:
    """A detector fitted like the campaign's: tracks as groups, cross-fitted calibration."""
    frames = np.concatenate([road_frames(60, seed=s) for s in range(4)])
    groups = np.repeat([1, 2, 3, 4], 60)
    det = make_detector("sae", epochs=3, batch_size=32, far=0.05, progress=False, **PRE)
    return det.fit(frames, groups=groups)


@pytest.mark.parametrize("horizon, mode", [(1, "max"), (3, "max"), (2, "forecast")])
def test_from_detector_equals_the_campaigns_explicit_computation(
    crossfitted, horizon: int, mode: str
) -> None:
    det = crossfitted
    mon = Monitor.from_detector(det, CALIBRATED, horizon=horizon, mode=mode)
    # what testbed/evaluation.py ensure_monitor computed by hand before the policy existed
    series = det.val_errors_
    flt = ARFilter.fit(series, horizon=horizon, mode=mode)
    calibration = calibrate(filter_series(flt, series), far=det.config.far)
    explicit = Monitor(det, CALIBRATED, flt, calibration=calibration)
    assert mon.calibration == calibration  # every field, θ included, bit for bit
    assert mon.bands.cuts == explicit.bands.cuts
    assert mon.filter.meta() == flt.meta()
    assert mon.calibration.threshold(det.config.far) == calibration.thresholds[0][1]


def test_without_a_filter_the_bands_use_the_detectors_own_calibration(crossfitted) -> None:
    det = crossfitted
    mon = Monitor.from_detector(det, CALIBRATED, filter="none")
    assert mon.calibration == det.calibration_
    assert mon.bands.cuts[0] == det.threshold_


def test_a_monitor_built_without_calibration_applies_the_policy(crossfitted) -> None:
    det = crossfitted
    flt = WindowMax(4)
    mon = Monitor(det, CALIBRATED, flt)
    assert mon.calibration == calibrate(filter_series(flt, det.val_errors_), far=det.config.far)


def test_recalibrate_applies_the_policy_to_the_new_errors(crossfitted, tmp_path: Path) -> None:
    mon = Monitor.from_detector(crossfitted, CALIBRATED, horizon=2)
    loaded = Monitor.load(mon.save(tmp_path / "m"))
    nominal = road_frames(150, seed=12)
    cal = loaded.recalibrate(nominal, far=0.02)
    errors = loaded.detector.decision_function(nominal)
    refit = ARFilter.fit(errors, horizon=2, mode="max")
    assert loaded.filter.meta() == refit.meta()
    assert cal == calibrate(filter_series(refit, errors), far=0.02) == loaded.calibration
    assert loaded.detector.threshold_ == calibrate(errors, far=0.02).thresholds[0][1]
    assert loaded.bands == CALIBRATED.signals["novelty"].resolve(cal.threshold)


def test_loaded_detector_needs_explicit_errors(crossfitted, tmp_path: Path) -> None:
    loaded = Monitor.load(Monitor.from_detector(crossfitted, CALIBRATED).save(tmp_path / "m"))
    det = loaded.detector
    assert det.val_errors_ is None  # errors are not saved
    with pytest.raises(CalibrationError, match="no nominal errors"):
        Monitor.from_detector(det, CALIBRATED)
    with pytest.raises(CalibrationError, match="FAR bands need a calibration"):
        Monitor(det, CALIBRATED, WindowMax(3))
    assert Monitor(det, CALIBRATED, NoFilter()).calibration == det.calibration_
    errors = det.decision_function(road_frames(100, seed=3))
    mon = Monitor.from_detector(det, CALIBRATED, errors=errors)
    assert mon.calibration == calibrate(filter_series(mon.filter, errors), far=det.config.far)


def run_cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="deepguard")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def test_cli_train_gives_the_theta_of_from_detector(tmp_path: Path, capsys) -> None:
    """`deepguard monitor train` and Monitor.from_detector: same detector, same frames, same θ."""
    frames = np.concatenate([road_frames(150, seed=1), fog(road_frames(5, seed=1), 0.1)])
    np.savez(tmp_path / "nominal.npz", frames=frames)
    argv = ["monitor", "train", str(tmp_path / "nominal.npz"), "--out", str(tmp_path / "m")]
    argv += ["--detector", "dae", "--epochs", "3", "--val-fraction", "0.3", "--far", "0.04"]
    argv += ["--crop", "0", "4", "0", "0", "--resize", "18x24", "--horizon", "2", "--quiet"]
    assert run_cli([*argv, "--threads", "1"]) == 0
    capsys.readouterr()
    cli = Monitor.load(tmp_path / "m")
    det = make_detector(
        "dae",
        epochs=3,
        val_fraction=0.3,
        far=0.04,
        crop=(0, 4, 0, 0),
        resize=(18, 24),
        progress=False,
    ).fit(frames)
    api = Monitor.from_detector(det, CALIBRATED, horizon=2)
    assert cli.calibration == api.calibration and cli.bands.cuts == api.bands.cuts
    assert cli.calibration.threshold(0.04) == api.calibration.threshold(0.04)
