"""Detectors, the Monitor pipeline, fault handling and persistence."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from monitor_synth import PRE, SHAPE, fog, night, road_frames, snow

from deepguard.monitors import (
    DETECTORS,
    DetectorError,
    Monitor,
    WindowMax,
    make_detector,
)
from deepguard.specs import DeepGuardError, Verdict, load_spec, shipped_spec_path

CALIBRATED = load_spec(shipped_spec_path("deepguard-calibrated"))


def auc(neg: np.ndarray, pos: np.ndarray) -> float:
    """Probability that a perturbed frame scores above a nominal one."""
    return float((pos[:, None] > neg[None, :]).mean())


@pytest.mark.parametrize("name", DETECTORS)
def test_detector_separates_nominal_from_perturbed(trained: dict, name: str) -> None:
    det = trained[name]
    held_out = road_frames(120, seed=7)
    e_nom = det.decision_function(held_out)
    assert e_nom.shape == (120,) and np.isfinite(e_nom).all() and (e_nom > 0).all()
    for perturb in (fog, night, snow):
        e_bad = det.decision_function(perturb(held_out))
        assert auc(e_nom, e_bad) > 0.95, (name, perturb.__name__)
        assert det.predict(perturb(held_out)).mean() > 0.9, (name, perturb.__name__)
    assert det.predict(held_out).mean() < 0.3  # θ at FAR 0.05 from validation errors
    assert det.threshold_ == pytest.approx(det.calibration_.threshold(0.05))


def test_training_is_seeded_and_deterministic(nominal: np.ndarray) -> None:
    a = make_detector("dae", epochs=2, seed=3, progress=False, **PRE).fit(nominal[:200])
    b = make_detector("dae", epochs=2, seed=3, progress=False, **PRE).fit(nominal[:200])
    np.testing.assert_array_equal(
        a.decision_function(nominal[:50]), b.decision_function(nominal[:50])
    )
    assert a.training_.train_losses == b.training_.train_losses


def test_early_stopping_stops_and_restores_best(nominal: np.ndarray) -> None:
    det = make_detector("sae", epochs=200, patience=1, lr=5e-2, progress=False, **PRE)
    det.fit(nominal[:200])
    t = det.training_
    assert t.epochs_run < 200
    assert t.best_val_error == min(t.val_errors)
    assert t.n_train + t.n_val == 200


def test_groups_hold_out_whole_tracks(nominal: np.ndarray) -> None:
    groups = np.repeat([3, 1, 2, 7, 5], 40)  # five "tracks" of 40 frames
    det = make_detector("sae", epochs=1, val_fraction=0.4, val_split="group", progress=False, **PRE)
    det.fit(nominal[:200], groups=groups)
    assert det.training_.n_val == 80  # the last two groups in recording order (7 and 5)
    tails = make_detector(
        "sae", epochs=1, val_fraction=0.25, val_split="group_tail", progress=False, **PRE
    )
    tails.fit(nominal[:200], groups=groups)
    assert tails.training_.n_val == 50  # the last 10 frames of each of the five groups
    blocks = make_detector(
        "sae", epochs=1, val_fraction=0.25, val_split="blocks", val_block=10, progress=False, **PRE
    )
    blocks.fit(nominal[:200])
    assert blocks.training_.n_val == 50  # blocks 2, 6, 10, 14, 18 of ten frames each
    with pytest.raises(DetectorError, match="one entry per frame"):
        det.fit(nominal[:200], groups=groups[:10])


def test_error_is_paper_eq5(trained: dict) -> None:
    """decision_function = mean over C·H·W of the squared difference, on preprocessed input."""
    import torch

    det = trained["sae"]
    frames = road_frames(5, seed=11)
    x = det.preprocess(frames)
    with torch.inference_mode():
        rec = det.net_(x)
    expected = ((rec - x) ** 2).mean(dim=(1, 2, 3)).double().numpy()
    np.testing.assert_allclose(det.decision_function(frames), expected, rtol=1e-6)


def test_unknown_detector_and_bad_options() -> None:
    with pytest.raises(DetectorError, match="known: sae"):
        make_detector("pca")
    with pytest.raises(DetectorError):
        make_detector("vae", no_such_option=1)
    with pytest.raises(DeepGuardError, match="not fitted"):
        make_detector("sae").decision_function(np.zeros((1, 96, 96, 3), np.uint8))


@pytest.mark.parametrize("name", DETECTORS)
def test_step_equals_score_batch_and_bands_follow_scores(trained: dict, name: str) -> None:
    mon = Monitor.from_detector(trained[name], CALIBRATED, filter="ar", horizon=2)
    frames = np.concatenate([road_frames(30, seed=5), fog(road_frames(10, seed=5))])
    batch = mon.score_batch(frames)
    verdicts = [mon.step(f) for f in frames]
    assert all(type(v) is Verdict and not v.fault for v in verdicts)
    np.testing.assert_allclose([v.error for v in verdicts], batch.errors, rtol=1e-5)
    np.testing.assert_allclose([v.score for v in verdicts], batch.scores, rtol=1e-5)
    assert [v.zone for v in verdicts] == [mon.bands.zone_of(v.score) for v in verdicts]
    assert verdicts[-1].zone == len(mon.bands.zones) - 1  # heavy fog: top band B3
    mon.reset()
    assert mon.step(frames[0]).score == pytest.approx(batch.scores[0], rel=1e-5)


GARBAGE = st.one_of(
    hnp.arrays(
        dtype=st.sampled_from([np.uint8, np.float32, np.float64, np.int32, np.bool_]),
        shape=hnp.array_shapes(min_dims=0, max_dims=4, max_side=6),
    ),
    hnp.arrays(
        dtype=np.float32, shape=st.just(SHAPE), elements=st.floats(allow_nan=True, width=32)
    ),
    hnp.arrays(dtype=np.float64, shape=st.just(SHAPE), elements=st.sampled_from([np.nan, 1.0])),
    st.none(),
    st.text(max_size=5),
    st.lists(st.integers(0, 255), max_size=5),
)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(frame=GARBAGE)
def test_monitor_never_raises_on_garbage(trained: dict, frame: object) -> None:
    mon = Monitor(trained["vae"], CALIBRATED, WindowMax(3))
    v = mon.step(frame)  # type: ignore[arg-type]
    assert type(v) is Verdict
    if v.fault:
        assert math.isnan(v.score) and v.reason
    else:
        assert math.isfinite(v.score) and 0 <= v.zone < len(mon.bands.zones)
    assert not mon.step(road_frames(1, seed=2)[0]).fault  # still works afterwards


def test_nan_frame_and_internal_exception_are_faults(trained: dict) -> None:
    mon = Monitor(trained["lstm"], CALIBRATED)
    bad = road_frames(1)[0].astype(np.float32)
    bad[3, 3, 0] = np.nan
    assert "NaN" in mon.step(bad).reason
    assert "shape" in mon.step(np.zeros((96, 96, 3), np.uint8)).reason

    class Boom:
        def update(self, x: float) -> float:
            raise RuntimeError("boom")

        def reset(self) -> None: ...

    mon.filter = Boom()  # type: ignore[assignment]
    v = mon.step(road_frames(1)[0])
    assert v.fault and "boom" in v.reason


@pytest.mark.parametrize("name", ["vae", "lstm", "cae"])
def test_save_load_round_trip_identical_scores(trained: dict, tmp_path, name: str) -> None:
    mon = Monitor.from_detector(trained[name], CALIBRATED, filter="ar", horizon=3)
    frames = road_frames(40, seed=8)
    before = mon.score_batch(frames)
    mon.save(tmp_path / "m")
    loaded = Monitor.load(tmp_path / "m")
    after = loaded.score_batch(frames)
    np.testing.assert_array_equal(before.errors, after.errors)
    np.testing.assert_array_equal(before.scores, after.scores)
    np.testing.assert_array_equal(before.bands, after.bands)
    assert loaded.bands == mon.bands
    assert loaded.detector.preprocessing == mon.detector.preprocessing
    assert loaded.detector.threshold_ == mon.detector.threshold_
    assert loaded.calibration == mon.calibration is not None
    meta = json.loads((tmp_path / "m" / "monitor.json").read_text())
    assert len(meta["weights_sha256"]) == 64 and meta["filter"]["kind"] == "ar"


def test_default_preprocessing_crops_carracing_indicator_bar() -> None:
    det = make_detector("sae")
    pre = det.preprocessing
    assert pre.input_shape == (96, 96, 3) and pre.crop == (0, 12, 0, 0)
    frame = np.zeros((1, 96, 96, 3), np.uint8)
    frame[:, 84:] = 255  # indicator bar only
    assert float(pre.apply(frame).max()) == 0.0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["vae", "denoising"])
def test_training_20k_frames_within_minutes(name: str) -> None:
    """Issue 3: training runs within a few minutes on 2 cores for ~20k 96×96 frames."""
    import time

    import torch

    torch.set_num_threads(2)
    frames = road_frames(20_000, seed=1, shape=(96, 96, 3))
    t0 = time.perf_counter()
    det = make_detector(name, epochs=5, progress=False).fit(frames)
    assert time.perf_counter() - t0 < 300
    assert det.threshold_ is not None
