"""End-to-end acceptance runs (``pytest -m slow``). They use the trained DAVE-2 in the cache
(``runs/cache``) and, when it is missing, collect the nominal data and train it first (a few
minutes on 2 cores), so they never skip."""

from __future__ import annotations

import pytest

from deepguard.testbed.errors import ArtifactMissing

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def dave2():
    from deepguard.testbed.data import collect, load_dataset
    from deepguard.testbed.models import ADSDriver, train_ads

    try:
        return ADSDriver.load("dave2")
    except ArtifactMissing:
        try:
            data = load_dataset()
        except ArtifactMissing:
            data = collect(progress=False)
        train_ads("dave2", data, progress=False)
        return ADSDriver.load("dave2")


def test_dave2_nominal_success_on_unseen_tracks(dave2) -> None:
    from deepguard.testbed.sweep import misbehaviour_sweep, unseen_tracks

    (row,) = misbehaviour_sweep(dave2, unseen_tracks(10), steps=800, progress=False)
    assert row["rate"] <= 0.1  # ≥ 90 % of unseen-track runs without a misbehaviour


def test_dave2_misbehaves_in_heavy_fog_not_in_light_fog(dave2) -> None:
    from deepguard.testbed.sweep import misbehaviour_sweep, unseen_tracks

    heavy, light = misbehaviour_sweep(
        dave2, unseen_tracks(10), steps=600, anomalies=[("fog", 1.0), ("fog", 0.15)], progress=False
    )
    assert heavy["rate"] >= 0.3 and light["rate"] <= 0.2


def test_guard_escalates_before_the_unguarded_misbehaviour(dave2, tmp_path) -> None:
    from deepguard.testbed.anomalies import AnomalyConfig, Ramp
    from deepguard.testbed.sweep import guarded_vs_unguarded, nominal_monitor

    monitor = nominal_monitor("vae", save=False)
    fog = AnomalyConfig(kind="fog", seed=1000, ramp=Ramp(start=100, duration=400))
    out = guarded_vs_unguarded(dave2, monitor, 1000, fog, steps=800, log_dir=tmp_path)
    assert out["unguarded_first_misbehaviour_step"] is not None
    assert out["escalated_before"], out
