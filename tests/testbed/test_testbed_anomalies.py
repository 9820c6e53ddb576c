"""Anomaly injection: seeded, ramped, rate ranges, every effect visible, fast."""

from __future__ import annotations

import time

import numpy as np
import pytest
from pydantic import ValidationError

from deepguard.testbed.anomalies import EFFECTS, RATES, AnomalyConfig, AnomalyInjector, Ramp


@pytest.fixture(scope="module")
def frame() -> np.ndarray:
    rng = np.random.default_rng(0)
    img = np.full((96, 96, 3), (102, 204, 102), np.uint8)
    img[:, 36:60] = 105
    return np.clip(img + rng.integers(-5, 5, img.shape), 0, 255).astype(np.uint8)


def _full(kind: str, level: float = 1.0, seed: int = 0) -> AnomalyInjector:
    return AnomalyInjector(
        AnomalyConfig(kind=kind, seed=seed, ramp=Ramp(start=0, duration=1, lo=level, hi=level))
    )


def test_rates_follow_selforacle_ranges() -> None:
    assert RATES == {"rain": (100.0, 10_000.0), "fog": (100.0, 2_000.0), "snow": (100.0, 800.0)}
    inj = AnomalyInjector(AnomalyConfig(kind="rain+fog+snow", ramp=Ramp(start=10, duration=100)))
    assert inj.rate("rain", 0) == 0.0
    assert inj.rate("rain", 110) == 10_000.0 and inj.rate("fog", 110) == 2_000.0
    assert inj.rate("snow", 60) == pytest.approx(100 + 700 * 0.5)
    assert inj.rate("night", 60) == 0.0


@pytest.mark.parametrize("kind", EFFECTS + ("rain+night", "fog+snow"))
def test_each_effect_changes_the_frame_and_grows_with_intensity(kind: str, frame) -> None:
    step = 400  # day/night cycle: at its darkest
    lo = np.abs(_full(kind, 0.1)(frame, step).astype(float) - frame).mean()
    hi = np.abs(_full(kind, 1.0)(frame, step).astype(float) - frame).mean()
    assert 0 < lo < hi
    assert hi > 25  # strong at high intensity


def test_seeded_and_reproducible(frame) -> None:
    a, b, c = _full("rain", seed=1), _full("rain", seed=1), _full("rain", seed=2)
    fa = [a(frame, s) for s in range(5)]
    assert all(np.array_equal(x, b(frame, s)) for s, x in enumerate(fa))
    assert not np.array_equal(fa[0], c(frame, 0))
    a.reset()
    assert np.array_equal(a(frame, 0), fa[0])


def test_none_and_zero_intensity_are_identity(frame) -> None:
    assert _full("none")(frame, 5) is frame
    inj = AnomalyInjector(AnomalyConfig(kind="fog", ramp=Ramp(start=100, duration=10)))
    assert inj(frame, 50) is frame


def test_config_is_frozen_and_strict() -> None:
    with pytest.raises(ValidationError):
        AnomalyConfig(kind="hail")
    with pytest.raises(ValidationError):
        AnomalyConfig(kind="fog", colour="grey")
    cfg = AnomalyConfig(kind="fog+night")
    assert cfg.effects == ("night", "fog")
    with pytest.raises(ValidationError):
        cfg.kind = "rain"


def test_fast(frame) -> None:
    inj = _full("rain+night")
    inj(frame, 0)
    t0 = time.perf_counter()
    for s in range(100):
        inj(frame, s)
    assert (time.perf_counter() - t0) / 100 < 10e-3  # ~1-3 ms on an idle core
