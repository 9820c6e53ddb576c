"""Tail models for low-FAR cuts (issue 22 item 2): Gamma, peaks over threshold, empirical."""

from __future__ import annotations

import doctest
import importlib
import json
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import optimize, stats

from deepguard.monitors import (
    GammaFitWarning,
    SignalCalibration,
    TailFit,
    calibrate,
    calibrate_signal,
    fit_tail,
    tail_report,
)
from deepguard.monitors.tail import MIN_EXCEEDANCES
from deepguard.specs import CalibrationError

N_TRAIN, N_HELD = 20_000, 200_000


def _mixture_ppf(p: float) -> float:
    """97 % Gamma(4, 0.1) with 3 % Gamma(2, 0.6): a body and a second, wider mode (excursions)."""

    def sf(x: float) -> float:
        return 0.97 * stats.gamma.sf(x, 4.0, scale=0.1) + 0.03 * stats.gamma.sf(x, 2.0, scale=0.6)

    return float(optimize.brentq(lambda x: sf(x) - (1 - p), 1e-6, 50.0, xtol=1e-12))


def _mixture(rng: np.random.Generator, n: int) -> np.ndarray:
    wide = rng.random(n) < 0.03
    return np.where(wide, rng.gamma(2.0, 0.6, n), rng.gamma(4.0, 0.1, n))


HEAVY = {
    "lognormal": (lambda r, n: r.lognormal(0.0, 1.0, n), lambda p: stats.lognorm.ppf(p, 1.0)),
    "pareto": (lambda r, n: r.pareto(3.0, n) + 1.0, lambda p: stats.pareto.ppf(p, 3.0)),
    "mixture": (_mixture, _mixture_ppf),
}


def _quiet_fit(x: np.ndarray, method: str, far: float) -> TailFit:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GammaFitWarning)
        return fit_tail(x, method, far=[far])  # type: ignore[arg-type]


@pytest.mark.parametrize("far", [0.01, 0.001])
@pytest.mark.parametrize("method", ["gamma", "pot", "empirical", "auto"])
def test_on_gamma_data_every_method_finds_the_true_quantile(method: str, far: float) -> None:
    x = np.random.default_rng(0).gamma(3.0, 0.02, N_TRAIN)
    true = stats.gamma.ppf(1 - far, 3.0, scale=0.02)
    fit = fit_tail(x, method, far=[far])  # type: ignore[arg-type]
    assert fit.threshold(far) == pytest.approx(true, rel=0.05)
    if method == "auto":
        assert fit.method == "gamma" and fit.reason == "the Gamma fits well"


@pytest.mark.parametrize("kind", sorted(HEAVY))
def test_on_heavy_tails_the_gamma_misplaces_the_low_far_cut_and_pot_does_not(kind: str) -> None:
    sample, ppf = HEAVY[kind]
    rng = np.random.default_rng(1)
    train, held = sample(rng, N_TRAIN), sample(rng, N_HELD)
    far = 0.001
    true = ppf(1 - far)
    measured = {}
    for method in ("gamma", "pot", "empirical", "auto"):
        cut = _quiet_fit(train, method, far).threshold(far)
        measured[method] = float(np.mean(held >= cut))
        if method != "gamma":
            assert cut == pytest.approx(true, rel=0.15), method
            assert 0.5 * far <= measured[method] <= 1.6 * far, (method, measured)
    assert measured["gamma"] > 4 * far, measured  # measured 8-18x on these samples
    assert _quiet_fit(train, "auto", far).method == "pot"


def test_auto_rejects_a_gamma_whose_body_fits_but_whose_tail_does_not() -> None:
    x = np.random.default_rng(0).lognormal(0.0, 1.0, N_TRAIN)
    gamma = calibrate(x, far=0.001)  # no warning: KS D ≈ 0.07
    assert gamma.ks_statistic < 0.1
    fit = fit_tail(x, "auto", far=[0.01, 0.001])
    assert fit.method == "pot" and "tail is off" in fit.reason
    assert fit.gamma is not None and fit.gamma.ks_statistic == pytest.approx(gamma.ks_statistic)


def test_auto_falls_back_to_the_empirical_quantile_then_to_the_warning_gamma() -> None:
    rng = np.random.default_rng(3)
    few = rng.lognormal(0.0, 1.5, 200)  # 20 exceedances of the 0.9 quantile: no POT
    fit = _quiet_fit(few, "auto", 0.05)
    assert fit.method == "empirical" and "exceedances" in fit.reason
    assert fit.threshold(0.05) == pytest.approx(np.quantile(few, 0.95), rel=1e-12)
    tiny = np.r_[rng.gamma(20, 0.01, 45), rng.gamma(20, 0.03, 15)]  # 60 scores, two modes
    with pytest.warns(GammaFitWarning, match="neither POT nor the empirical quantile"):
        fit = fit_tail(tiny, "auto", far=[0.05])
    assert fit.method == "gamma" and fit.requested == "auto"


def test_pot_is_spots_formula() -> None:
    x = np.random.default_rng(4).lognormal(0.0, 0.8, 5000)
    fit = fit_tail(x, "pot", far=0.001, u_quantile=0.95)
    pot = fit.pot
    assert pot is not None and pot.u == pytest.approx(np.quantile(x, 0.95))
    exceed = x[x > pot.u] - pot.u
    xi, _, sigma = stats.genpareto.fit(exceed, floc=0)
    assert pot.n_exceed == exceed.size and pot.zeta == exceed.size / x.size
    want = pot.u + sigma / xi * ((pot.zeta / 0.001) ** xi - 1)
    assert fit.threshold(0.001) == pytest.approx(want, rel=1e-9)


@pytest.mark.parametrize(
    "scores, method, far, match",
    [
        (np.linspace(0.1, 1.0, 100), "pot", 0.01, f"at least {MIN_EXCEEDANCES} exceedances"),
        (np.linspace(0.1, 1.0, 1000), "pot", 0.2, "not below ζ"),
        (np.random.default_rng(0).lognormal(size=2000), "pot", 1e-300, "too far|too small"),
        (np.linspace(0.1, 1.0, 500), "empirical", 0.01, "n·FAR = 500·0.01 = 5 < 10"),
        (np.linspace(0.1, 1.0, 5000), "empirical", 0.7, "not a tail"),
        ([0.1, math.nan] * 50, "pot", 0.05, "not finite"),
        ([0.1, math.inf] * 50, "empirical", 0.05, "not finite"),
        ([0.5] * 100, "pot", 0.05, "identical"),
        ([0.5, 0.6] * 5, "auto", 0.05, "at least 20"),
        (np.linspace(0.1, 1.0, 500), "pot", 1.5, r"in \(0, 1\)"),
        (np.linspace(0.1, 1.0, 500), "weibull", 0.05, "unknown tail method"),
        (["a"] * 30, "pot", 0.05, "must be numbers"),
    ],
)
def test_refusals_are_calibration_errors(scores, method: str, far: float, match: str) -> None:
    with pytest.raises(CalibrationError, match=match):
        fit_tail(scores, method, far=far)  # type: ignore[arg-type]


def test_auto_names_every_refusal_when_nothing_fits() -> None:
    scores = np.r_[np.full(49, 0.04), 1e4]  # the Gamma refuses the outlier; too few for the rest
    with pytest.raises(CalibrationError, match="auto tail: Gamma refused.*POT.*empirical"):
        fit_tail(scores, "auto", far=0.05)


def test_a_fit_refuses_a_far_it_cannot_place_later() -> None:
    fit = fit_tail(np.random.default_rng(5).lognormal(size=3000), "empirical", far=0.01)
    with pytest.raises(CalibrationError, match="too few nominal steps"):
        fit.threshold(0.001)


@settings(max_examples=40)
@given(
    sigma=st.floats(0.2, 2.0),
    n=st.integers(300, 3000),
    seed=st.integers(0, 2**16),
    fars=st.lists(st.floats(0.001, 0.09), min_size=2, max_size=4, unique=True),
)
def test_cuts_decrease_with_the_far_and_the_empirical_one_is_numpys(
    sigma: float, n: int, seed: int, fars: list[float]
) -> None:
    x = np.random.default_rng(seed).lognormal(0.0, sigma, n)
    for method in ("pot", "empirical"):
        try:
            fit = fit_tail(x, method, far=fars)  # type: ignore[arg-type]
        except CalibrationError:
            continue
        cuts = [fit.threshold(f) for f in sorted(fars)]
        assert all(a >= b for a, b in zip(cuts, cuts[1:]))
        if method == "pot":
            assert fit.pot is not None and min(cuts) > fit.pot.u
        else:
            want = [float(np.quantile(x, 1 - f)) for f in sorted(fars)]
            assert cuts == pytest.approx(want, rel=1e-12)


@settings(max_examples=40)
@given(
    scores=st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=80),
    method=st.sampled_from(["gamma", "pot", "empirical", "auto"]),
)
def test_any_input_fits_or_raises_calibration_error(scores: list[float], method: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            fit = fit_tail(scores, method, far=0.05)  # type: ignore[arg-type]
        except CalibrationError:
            return
    assert math.isfinite(fit.threshold(0.05))


# --------------------------------------------------------------------------- calibrate_signal
def _zero_inflated(n: int = 6000, seed: int = 6) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.where(rng.random(n) < 0.3, 0.0, rng.lognormal(0.0, 1.0, n))


def test_calibrate_signal_default_is_unchanged() -> None:
    scores = _zero_inflated()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GammaFitWarning)
        cal = calibrate_signal(scores, [0.01, 0.003])
        q = float(np.mean(scores > 0))
        before = calibrate(scores[scores > 0], far=[0.01 / q, 0.003 / q])
    assert cal.tail == "gamma" and cal.tail_fit is None and cal.gamma == before
    assert cal.threshold(0.003) == before.threshold(0.003 / q)
    dumped = json.loads(cal.model_dump_json())
    assert "tail" not in dumped and "tail_fit" not in dumped  # serialized as before
    assert set(dumped) == {
        "scale",
        "n",
        "n_positive",
        "score_mean",
        "score_max",
        "gamma",
        "empirical_far",
    }
    assert SignalCalibration.model_validate_json(cal.model_dump_json()) == cal


@pytest.mark.parametrize("tail", ["pot", "empirical", "auto"])
def test_calibrate_signal_records_the_tail_it_used(tail: str) -> None:
    scores = _zero_inflated()
    cal = calibrate_signal(scores, [0.01], tail=tail)  # type: ignore[arg-type]
    q = cal.positive_fraction
    assert cal.tail == ("pot" if tail == "auto" else tail)
    assert cal.tail_fit is not None and cal.tail_fit.requested == tail
    assert cal.threshold(0.01) == cal.tail_fit.threshold(0.01 / q)
    assert 0.007 <= np.mean(scores >= cal.threshold(0.01)) <= 0.013
    again = SignalCalibration.model_validate_json(cal.model_dump_json())
    assert again == cal and again.threshold(0.01) == cal.threshold(0.01)


def test_calibrate_signal_tail_refusals_name_the_positive_scores() -> None:
    with pytest.raises(CalibrationError, match="positive nominal scores: POT: .* exceed"):
        calibrate_signal([0.0] * 100 + [0.1 + 0.01 * i for i in range(100)], [0.05], tail="pot")
    with pytest.raises(CalibrationError, match="given absolute cuts"):
        calibrate_signal([0.1 * (1 + i % 9) for i in range(100)], scale="error").threshold(0.05)


# --------------------------------------------------------------------------- report
def test_tail_report_measures_each_cut_on_held_out_scores() -> None:
    rng = np.random.default_rng(7)
    train, held = rng.lognormal(size=N_TRAIN), rng.lognormal(size=N_TRAIN)
    rep = tail_report(train, held, [0.05, 0.0001])
    assert rep.n_train == rep.n_held_out == N_TRAIN and rep.positive_fraction == 1.0
    assert len(rep.rows) == 8 and rep.gamma_ks == pytest.approx(calibrate(train).ks_statistic)
    by = {(r.method, r.far): r for r in rep.rows}
    for method in ("gamma", "pot", "empirical", "auto"):
        row = by[(method, 0.05)]
        assert row.train_quantile == pytest.approx(np.quantile(train, 0.95))
        assert row.cut is not None and row.held_out_far == np.mean(held >= row.cut)
    assert by[("empirical", 0.0001)].cut is None and "too few" in by[("empirical", 0.0001)].refused
    assert "| 0.05 | pot | pot |" in rep.table()


@pytest.mark.parametrize("module", ["tail", "tail_report", "signal_calibration"])
def test_docstring_examples(module: str) -> None:
    mod = importlib.import_module(f"deepguard.monitors.{module}")
    assert doctest.testmod(mod, optionflags=doctest.ELLIPSIS).failed == 0
