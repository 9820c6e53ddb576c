"""AR(m) online recursion (paper eq. 7) versus statsmodels' own prediction."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from statsmodels.tsa.ar_model import AutoReg, ar_select_order

from deepguard.monitors import ARFilter, WindowMax
from deepguard.monitors.filters import filter_from_meta
from deepguard.specs import CalibrationError


def ar_series(n: int, phis: tuple[float, ...], c: float = 0.01, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    y = np.full(n, c / (1 - sum(phis)))
    for t in range(len(phis), n):
        y[t] = c + sum(p * y[t - 1 - i] for i, p in enumerate(phis))
        y[t] += 0.002 * rng.standard_normal()
    return y


@pytest.mark.parametrize("horizon", [1, 2, 5])
@pytest.mark.parametrize("phis", [(0.6,), (0.5, 0.2), (0.4, 0.1, 0.25)])
def test_online_forecast_matches_statsmodels_predict(horizon: int, phis: tuple) -> None:
    y = ar_series(400, phis, seed=len(phis) + horizon)
    sel = ar_select_order(y, maxlag=8, ic="bic", trend="c")
    res = AutoReg(y, lags=sel.ar_lags, trend="c").fit()
    f = ARFilter.fit(y, maxlag=8, ic="bic", horizon=horizon, mode="forecast")
    assert f.order == max(sel.ar_lags)
    np.testing.assert_allclose(f.coefs[-1], res.params[-1], rtol=1e-12)
    m, checked = f.order, 0
    for t in range(len(y) - horizon):
        score = f.update(y[t])
        if t + 1 < m:
            assert f.forecast is None and score == y[t]
            continue
        if t % 7 and horizon > 1:  # dynamic predict is slow: check every 7th origin
            continue
        expected = res.predict(start=t + 1, end=t + horizon, dynamic=True)[-1]
        assert abs(f.forecast - expected) <= 1e-9
        assert score == f.forecast
        checked += 1
    assert checked > 40


def test_one_step_matches_full_in_sample_predict() -> None:
    y = ar_series(300, (0.5, 0.3), seed=9)
    res = AutoReg(y, lags=2, trend="c").fit()
    f = ARFilter.from_results(res, horizon=1, mode="forecast")
    pred = res.predict()  # one-step in-sample predictions, NaN before lag 2
    online = [f.update(x) for x in y[:-1]]
    online = np.array([np.nan, np.nan] + [s for s in online[1:]])
    np.testing.assert_allclose(online[2:], pred[2:], atol=1e-9, rtol=0)


def test_max_mode_never_below_current_and_reset_restarts() -> None:
    y = ar_series(200, (0.7,), seed=1)
    f = ARFilter.fit(y, horizon=3, mode="max")
    scores = [f.update(x) for x in y]
    assert all(s >= x for s, x in zip(scores, y))
    f.reset()
    assert f.forecast is None
    assert [f.update(x) for x in y] == scores


def test_max_mode_never_crosses_later_than_raw() -> None:
    y = ar_series(400, (0.8,), seed=2)
    f = ARFilter.fit(y, horizon=5, mode="max")
    theta = y.max() * 1.5
    ramp = np.linspace(y.mean(), theta * 1.3, 40)
    for x in y[-20:]:
        f.update(x)
    filt = np.array([f.update(x) for x in ramp])
    assert int(np.argmax(filt >= theta)) <= int(np.argmax(ramp >= theta))


def test_ar_with_momentum_anticipates_a_ramp() -> None:
    """An AR(2) with positive momentum extrapolates a rising error: it crosses θ earlier."""
    f = ARFilter(const=0.0005, coefs=(1.6, -0.65), horizon=5, mode="forecast")
    base = 0.0005 / (1 - 1.6 + 0.65)  # the stationary mean, 0.01
    ramp = np.r_[np.full(10, base), base + 0.002 * np.arange(40)]
    theta = base + 0.05
    filt = np.array([f.update(x) for x in ramp])
    assert int(np.argmax(filt >= theta)) < int(np.argmax(ramp >= theta))


def test_meta_round_trip_gives_same_scores() -> None:
    y = ar_series(300, (0.5, 0.2), seed=3)
    f = ARFilter.fit(y, horizon=2)
    g = filter_from_meta(f.meta())
    assert [f.update(x) for x in y] == [g.update(x) for x in y]


def test_fit_refuses_short_or_nonfinite_series() -> None:
    with pytest.raises(CalibrationError):
        ARFilter.fit(np.ones(10))
    with pytest.raises(CalibrationError):
        ARFilter.fit(np.r_[ar_series(100, (0.5,)), np.nan])


@settings(max_examples=40, deadline=None)
@given(xs=st.lists(st.floats(0, 1), min_size=1, max_size=30), window=st.integers(1, 6))
def test_window_max_is_trailing_maximum(xs: list[float], window: int) -> None:
    f = WindowMax(window)
    out = [f.update(x) for x in xs]
    assert out == [max(xs[max(0, i - window + 1) : i + 1]) for i in range(len(xs))]
