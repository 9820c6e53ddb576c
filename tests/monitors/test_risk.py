"""The learned risk signal: scores in [0, 1], the online stage equal to the offline features,
the integrity-checked artifact (tampering refused), and save/load through SignalMonitor."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from deepguard.monitors import ArtifactError, SignalError, SignalMonitor
from deepguard.monitors.reference import MapReading
from deepguard.monitors.risk import RiskFeatures, RiskSignal, features_of
from deepguard.monitors.risk_model import RiskModel, RiskTrainingConfig, train_risk_model

PATH = np.array([[0.0, 0.0], [60.0, 0.0]])


def reading(cte: float, steer: float, speed: float = 15.0) -> MapReading:
    return MapReading(cte, 0.0, speed, steer, 0.02, 40 / 6, 0.0, cte, 0.0, PATH)


def drive(n: int, seed: int) -> list[MapReading]:
    """A run drifting away from the centreline in its second half."""
    rng = np.random.default_rng(seed)
    ctes = np.concatenate([rng.normal(0, 0.2, n // 2), np.linspace(0, 5, n - n // 2)])
    return [reading(float(c), float(rng.normal(0, 0.1))) for c in ctes]


@pytest.fixture(scope="module")
def model() -> RiskModel:
    runs = [drive(120, seed) for seed in range(4)]
    x = np.concatenate([features_of(r, (5,)) for r in runs])
    y = np.concatenate([np.arange(120) >= 80 for _ in runs])
    config = RiskTrainingConfig(windows=(5,), epochs=12, hidden=8, batch=64)
    return train_risk_model(x, y, config, feature_names=RiskFeatures((5,)).names)


@settings(max_examples=50, deadline=None)
@given(x=arrays(np.float64, (7, 21), elements=st.floats(-1e6, 1e6)))
def test_the_predicted_probability_is_in_0_1(model: RiskModel, x: np.ndarray) -> None:
    p = model.predict(x)
    assert p.shape == (7,) and ((p >= 0.0) & (p <= 1.0)).all()


def test_the_model_learns_that_a_drift_away_from_the_centre_is_risky(model: RiskModel) -> None:
    scores = SignalMonitor(RiskSignal(model)).score_batch(drive(120, 99)).scores
    assert scores[100:].mean() > 0.5 > scores[:40].mean()


def test_the_online_stage_scores_what_the_offline_features_give(model: RiskModel) -> None:
    run = drive(60, 5)
    online = SignalMonitor(RiskSignal(model)).score_batch(run).scores
    assert online == pytest.approx(model.predict(features_of(run, (5,))), abs=1e-12)


def test_a_bad_reading_is_a_fault_and_leaves_the_window(model: RiskModel) -> None:
    run = drive(30, 1)
    bad = [*run[:10], run[10]._replace(path=None), *run[10:]]
    scores = SignalMonitor(RiskSignal(model)).score_batch(bad).scores
    assert math.isnan(scores[10]) and np.isfinite(np.delete(scores, 10)).all()
    rows = features_of(bad, (5,))
    assert np.isnan(rows[10]).all()


def test_a_saved_model_loads_with_the_same_predictions(model: RiskModel, tmp_path: Path) -> None:
    model.save(tmp_path / "m")
    loaded = RiskModel.load(tmp_path / "m")
    x = features_of(drive(40, 3), (5,))
    assert loaded.predict(x) == pytest.approx(model.predict(x), abs=1e-12)
    assert loaded.meta.trained_on["positives"] == model.meta.trained_on["positives"]


def test_tampered_artifacts_are_refused(model: RiskModel, tmp_path: Path) -> None:
    folder = model.save(tmp_path / "m")
    meta = json.loads((folder / "risk.json").read_text())
    meta["mean"][0] += 1.0  # an edited standardisation
    (folder / "risk.json").write_text(json.dumps(meta))
    with pytest.raises(ArtifactError, match="edited"):
        RiskModel.load(folder)
    folder = model.save(tmp_path / "n")
    with (folder / "weights.pt").open("ab") as fh:
        fh.write(b"\0")
    with pytest.raises(ArtifactError, match="sha256"):
        RiskModel.load(folder)
    with pytest.raises(ArtifactError, match="no risk.json"):
        RiskModel.load(tmp_path / "none")


def test_the_risk_signal_saves_and_loads_through_its_model(
    model: RiskModel, tmp_path: Path
) -> None:
    mon = SignalMonitor(RiskSignal(model), name="risk")
    mon.fit_bands(np.zeros(10), cuts={"B1": 0.5})
    model.path = None
    with pytest.raises(SignalError, match="save the risk model"):
        mon.save(tmp_path / "sig")
    model.save(tmp_path / "model")
    loaded = SignalMonitor.load(mon.save(tmp_path / "sig"))
    run = drive(30, 2)
    assert (loaded.score_batch(run).scores == mon.score_batch(run).scores).all()
    other = train_risk_model(
        features_of(drive(60, 7), (5,)),
        np.arange(60) > 40,
        RiskTrainingConfig(windows=(5,), epochs=1, hidden=8),
        feature_names=RiskFeatures((5,)).names,
    )
    other.save(tmp_path / "other")
    with pytest.raises(ArtifactError, match="another risk model"):
        SignalMonitor.load(tmp_path / "sig", model_dir=tmp_path / "other")


def test_training_refuses_one_class_or_non_finite_features() -> None:
    names = RiskFeatures((5,)).names
    x = np.zeros((10, 21))
    with pytest.raises(SignalError, match="both classes"):
        train_risk_model(x, np.zeros(10, bool), feature_names=names)
    x[0, 0] = math.nan
    with pytest.raises(SignalError, match="finite"):
        train_risk_model(x, np.arange(10) > 5, feature_names=names)


def test_a_model_of_other_features_is_refused(model: RiskModel) -> None:
    other = RiskModel(model.net, model.meta.model_copy(update={"features": ("a",) * 21}))
    with pytest.raises(SignalError, match="other features"):
        RiskSignal(other)
    with pytest.raises(SignalError):
        RiskSignal(object())
