"""Gamma calibration (paper eq. 6) against a direct scipy computation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from deepguard.monitors import (
    MIN_SAMPLES,
    GammaCalibration,
    GammaFitWarning,
    calibrate,
    resolve_bands,
)
from deepguard.specs import CalibrationError, DeepGuardError, load_spec, shipped_spec_path


def test_threshold_equals_direct_scipy_computation() -> None:
    errors = np.random.default_rng(3).gamma(3.0, 0.015, size=1000)
    fars = [0.05, 0.025, 0.01, 0.001]
    cal = calibrate(errors, far=fars)
    a, loc, scale = stats.gamma.fit(errors, floc=0)
    assert loc == 0 and cal.loc == 0
    assert math.isclose(cal.shape, a, rel_tol=1e-12) and math.isclose(cal.scale, scale)
    for far, theta in cal.thresholds:
        expected = stats.gamma.ppf(1 - far, a, loc=0, scale=scale)
        assert math.isclose(theta, expected, rel_tol=1e-12)
        assert math.isclose(cal.threshold(far), expected, rel_tol=1e-12)
    ks = stats.kstest(errors, "gamma", args=(a, 0, scale))
    assert math.isclose(cal.ks_statistic, ks.statistic)
    assert cal.ks_pvalue > 0.01  # the data are Gamma: the fit is good


def test_empirical_far_matches_requested_on_gamma_data() -> None:
    rng = np.random.default_rng(4)
    cal = calibrate(rng.gamma(5.0, 0.01, size=5000), far=0.05)
    held_out = rng.gamma(5.0, 0.01, size=20000)
    assert 0.04 < np.mean(held_out > cal.threshold(0.05)) < 0.06
    assert 0.04 < cal.empirical_far[0] < 0.06


@pytest.mark.parametrize(
    "errors, match",
    [
        ([0.1] * (MIN_SAMPLES - 1), "at least"),
        ([0.1, np.nan] + [0.2] * 30, "not finite"),
        ([0.1, np.inf] + [0.2] * 30, "not finite"),
        ([0.1, 0.0] + [0.2] * 30, "<= 0"),
        ([0.1, -0.3] + [0.2] * 30, "<= 0"),
        ([0.1] * 40, "identical"),
    ],
)
def test_bad_errors_raise_calibration_error(errors: list[float], match: str) -> None:
    with pytest.raises(CalibrationError, match=match) as info:
        calibrate(errors)
    assert isinstance(info.value, DeepGuardError)


@pytest.mark.parametrize("far", [0.0, 1.0, -0.1, 2.0])
def test_bad_far_raises(far: float) -> None:
    with pytest.raises(CalibrationError):
        calibrate(np.linspace(0.01, 0.1, 50), far=far)


def test_resolves_far_bands_of_shipped_spec() -> None:
    spec = load_spec(shipped_spec_path("deepguard-calibrated"))
    cal = calibrate(np.random.default_rng(5).gamma(4.0, 0.01, size=800))
    bands = cal.resolve(spec)
    expected = tuple(cal.threshold(f) for f in spec.signals["novelty"].cuts.values())
    assert bands.cuts == pytest.approx(expected, rel=1e-12)
    assert bands.zones == ("N", "B1", "B1+", "B2", "B3") and bands.source == "far"
    # a score at θ(FAR 0.05) is in B1, just below is nominal
    assert bands.zone_of(expected[0]) == 1 and bands.zone_of(expected[0] * 0.999) == 0


def test_far_bands_without_calibration_refused_absolute_bands_pass() -> None:
    with pytest.raises(CalibrationError):
        resolve_bands(load_spec(shipped_spec_path("deepguard-calibrated")))
    assert resolve_bands(load_spec(shipped_spec_path("deepguard"))).cuts == (
        0.05,
        0.055,
        0.059,
        0.069,
    )


def test_calibration_is_frozen_and_round_trips_json() -> None:
    cal = calibrate(np.random.default_rng(6).gamma(2.0, 0.02, size=100), far=(0.05, 0.01))
    again = GammaCalibration.model_validate_json(cal.model_dump_json())
    assert again == cal
    with pytest.raises(Exception):  # noqa: B017 - pydantic's frozen error
        cal.shape = 1.0  # type: ignore[misc]
    with pytest.raises(Exception):  # noqa: B017
        GammaCalibration.model_validate({**cal.model_dump(), "extra": 1})


@settings(max_examples=30, deadline=None)
@given(
    shape=st.floats(0.5, 20.0),
    scale=st.floats(1e-4, 1.0),
    fars=st.lists(st.floats(1e-4, 0.5), min_size=2, max_size=4, unique=True),
)
def test_thresholds_decrease_with_far(shape: float, scale: float, fars: list[float]) -> None:
    errors = np.random.default_rng(0).gamma(shape, scale, size=200)
    cal = calibrate(errors, far=fars)
    pairs = sorted(cal.thresholds)
    thetas = [t for _, t in pairs]
    assert all(b <= a for a, b in zip(thetas, thetas[1:]))
    for far, theta in pairs:
        assert cal.far_of(theta) == pytest.approx(far, rel=1e-6)


NOMINAL = np.random.default_rng(0).gamma(4.0, 0.01, size=200)


@pytest.mark.parametrize(
    "errors, far, match",
    [
        (np.r_[NOMINAL, 1e6], 0.05, "empirical quantile"),  # θ would be 28,690
        (np.r_[NOMINAL, 1e6], 0.001, "empirical quantile"),  # checked at FAR 0.05 as well
        (np.r_[NOMINAL, 10.0], 0.05, "empirical quantile"),  # θ 4× too high
        (NOMINAL, 1e-300, "not finite|too small"),  # θ = inf
        # a finite θ far past the data: 30 heavy-tailed errors, FAR 1e-15
        (np.random.default_rng(0).gamma(0.3, 0.01, 30), 1e-15, "largest nominal error"),
        (np.random.default_rng(1).uniform(1e307, 1.7e308, 50), 0.05, "fit failed"),
        (np.r_[NOMINAL, 1e308], 0.05, "fit failed"),
    ],
    ids=[
        "outlier",
        "outlier-small-far",
        "moderate-outlier",
        "far-1e-300",
        "extrapolated",
        "near-1e308",
        "one-1e308",
    ],
)
def test_degenerate_fits_are_refused(errors: np.ndarray, far: float, match: str) -> None:
    with pytest.raises(CalibrationError, match=match):
        calibrate(errors, far=far)


def test_threshold_refuses_a_degenerate_far_of_a_good_fit() -> None:
    cal = calibrate(NOMINAL)
    with pytest.raises(CalibrationError, match="too small"):
        cal.threshold(1e-300)
    narrow = cal.model_copy(update={"error_max": cal.threshold(0.05) / 20})
    with pytest.raises(CalibrationError, match="largest nominal error"):
        narrow.threshold(0.05)


def test_a_poor_fit_warns_with_the_ks_statistic() -> None:
    rng = np.random.default_rng(2)
    bimodal = np.r_[rng.gamma(50.0, 0.001, 500), rng.gamma(50.0, 0.003, 500)]
    with pytest.warns(GammaFitWarning, match=r"KS statistic 0\.\d+ > 0\.1, p = "):
        cal = calibrate(bimodal)
    assert cal.ks_statistic > 0.1


@settings(max_examples=40, deadline=None)
@given(
    shape=st.floats(0.5, 30.0),
    scale=st.floats(1e-4, 1.0),
    n=st.integers(50, 2000),
    seed=st.integers(0, 2**16),
)
def test_gamma_samples_are_never_refused_nor_warned_about(shape, scale, n, seed) -> None:
    import warnings

    errors = np.random.default_rng(seed).gamma(shape, scale, size=n)
    with warnings.catch_warnings():
        warnings.simplefilter("error", GammaFitWarning)
        cal = calibrate(errors, far=[0.05, 0.01, 0.001])
    assert all(math.isfinite(t) and t > 0 for _, t in cal.thresholds)
