"""Scoring backends of the camera monitor: the ONNX Runtime backends score what the float32
torch monitor scores, behind the same ``Monitor`` API and artifact."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from deepguard.monitors import (
    BACKENDS,
    ArtifactError,
    DetectorError,
    Monitor,
    make_detector,
    onnx_available,
)
from deepguard.monitors import backends as backends_module
from deepguard.specs import load_spec, shipped_spec_path

needs_onnx = pytest.mark.skipif(not onnx_available(), reason="onnx / onnxruntime not installed")
SPEC = load_spec(shipped_spec_path("deepguard-calibrated"))


def road_frames(n: int, seed: int = 0) -> np.ndarray:
    """Small road-like frames: grass, a grey band that drifts, noise."""
    rng = np.random.default_rng(seed)
    out = np.empty((n, 28, 24, 3), dtype=np.uint8)
    out[...] = (60, 160, 60)
    cols = np.arange(24)
    for i in range(n):
        out[i, :, np.abs(cols - (12 + 4 * np.sin(i / 15))) < 4] = (105, 105, 105)
    noise = rng.integers(-8, 9, size=out.shape)
    return np.clip(out.astype(np.int16) + noise, 0, 255).astype(np.uint8)


FRAMES = road_frames(240)


@pytest.fixture(scope="module", params=["sae", "vae", "cae"])
def monitor(request: pytest.FixtureRequest) -> Monitor:
    torch.manual_seed(0)
    # the testbed's preprocessing shape: crop the bottom rows, area-resize by 2
    det = make_detector(
        request.param,
        crop=(0, 4, 0, 0),
        resize=(12, 12),
        epochs=3,
        val_fraction=0.4,
        progress=False,
    ).fit(FRAMES[:160])
    return Monitor.from_detector(det, SPEC, filter="ar")


def test_the_default_backend_is_the_float32_torch_reference(monitor: Monitor) -> None:
    assert monitor.backend == "torch" and BACKENDS[0] == "torch"
    errors = monitor.score_batch(FRAMES).errors
    assert np.array_equal(errors, monitor.detector.decision_function(FRAMES))


@needs_onnx
@pytest.mark.parametrize("backend", ["onnx", "onnx-int8"])
def test_an_onnx_backend_steps_as_it_scores_a_batch(monitor: Monitor, backend: str) -> None:
    """``step`` over a run gives the scores of ``score_batch``: int8 too (its activations are
    quantized per call, so a batch is scored one frame per call)."""
    monitor.use_backend(backend)
    try:
        batch = monitor.score_batch(FRAMES[160:])
        stepped = [monitor.step(frame) for frame in FRAMES[160:]]
    finally:
        monitor.use_backend("torch")
    assert [v.zone for v in stepped] == batch.bands.tolist()
    assert np.allclose([v.score for v in stepped], batch.scores, rtol=1e-6, atol=0)


@needs_onnx
def test_onnx_float32_scores_the_same_errors_and_verdicts(monitor: Monitor) -> None:
    reference = monitor.score_batch(FRAMES)
    fast = monitor.use_backend("onnx").score_batch(FRAMES)
    monitor.use_backend("torch")
    assert np.allclose(fast.errors, reference.errors, rtol=1e-5, atol=0)
    assert np.array_equal(fast.bands, reference.bands)


@needs_onnx
def test_int8_errors_stay_within_a_percent_of_float32(monitor: Monitor) -> None:
    reference = monitor.score_batch(FRAMES)
    quantized = monitor.use_backend("onnx-int8").score_batch(FRAMES)
    monitor.use_backend("torch")
    relative = np.abs(quantized.errors / reference.errors - 1)
    assert float(relative.max()) < 0.01
    assert float(np.mean(quantized.bands == reference.bands)) >= 0.95


@needs_onnx
def test_bad_frames_are_faults_on_every_backend(monitor: Monitor) -> None:
    for backend in BACKENDS:
        monitor.use_backend(backend)
        assert monitor.step(np.zeros((5, 5, 3), np.uint8)).fault
        assert monitor.step(np.full((28, 24, 3), np.nan)).fault
        assert not monitor.step(FRAMES[0]).fault
        assert not monitor.step(FRAMES[0].astype(np.float64)).fault  # float pixels are frames
    monitor.use_backend("torch")


@needs_onnx
def test_the_artifact_keeps_float32_weights_and_names_its_backend(
    monitor: Monitor, tmp_path
) -> None:
    """A saved monitor remembers its backend; ``load`` may choose another; the hashes cover
    the backend's name like every other field."""
    reference = monitor.score_batch(FRAMES[:40]).scores
    monitor.use_backend("onnx-int8").save(tmp_path / "m")
    monitor.use_backend("torch")
    saved = json.loads((tmp_path / "m" / "monitor.json").read_text())
    assert saved["backend"] == "onnx-int8"
    loaded = Monitor.load(tmp_path / "m")
    assert loaded.backend == "onnx-int8"
    as_reference = Monitor.load(tmp_path / "m", backend="torch")
    assert np.array_equal(as_reference.score_batch(FRAMES[:40]).scores, reference)
    saved["backend"] = "onnx"  # a hand edit
    (tmp_path / "m" / "monitor.json").write_text(json.dumps(saved))
    with pytest.raises(ArtifactError, match="sha256"):
        Monitor.load(tmp_path / "m")


def test_unknown_backends_and_window_detectors_are_refused_by_name() -> None:
    det = make_detector(
        "lstm", crop=(0, 4, 0, 0), resize=(6, 6), epochs=1, val_fraction=0.4, progress=False
    )
    det.fit(FRAMES[:100])
    with pytest.raises(DetectorError, match="torch backend only"):
        Monitor.from_detector(det, SPEC, filter="none", backend="onnx")
    with pytest.raises(DetectorError, match="unknown scoring backend 'gpu'"):
        Monitor.from_detector(det, SPEC, filter="none", backend="gpu")  # type: ignore[arg-type]


def test_without_onnx_runtime_the_error_says_what_to_install(monitor: Monitor, monkeypatch) -> None:
    monkeypatch.setattr(backends_module, "onnx_available", lambda: False)
    with pytest.raises(DetectorError, match=r'pip install -e "\.\[onnx\]"'):
        monitor.use_backend("onnx")
    assert monitor.backend == "torch"  # the monitor is unchanged


@needs_onnx
def test_a_resize_by_a_fractional_factor_preprocesses_in_torch_before_the_graph() -> None:
    """Only an area resize by a whole factor exports into the graph; another resize runs in
    torch first, with the same errors."""
    torch.manual_seed(0)
    det = make_detector(
        "sae", crop=(0, 4, 0, 0), resize=(10, 9), epochs=1, val_fraction=0.4, progress=False
    ).fit(FRAMES[:100])
    fused = backends_module.make_scorer(det, "onnx")
    assert not fused.fused
    assert np.allclose(fused.errors(FRAMES), det.decision_function(FRAMES), rtol=1e-5)
    whole = make_detector(
        "sae", crop=(0, 4, 0, 0), resize=(12, 12), epochs=1, val_fraction=0.4, progress=False
    ).fit(FRAMES[:100])
    assert backends_module.make_scorer(whole, "onnx").fused


@needs_onnx
def test_int8_quantizes_the_large_layers_and_keeps_the_small_ones_float() -> None:
    """The VAE's two wide layers (frame ↔ hidden) read int8 weights; its 16-wide latent layers,
    which cost nothing to read but moved the errors most when quantized, stay float32."""
    import onnx

    torch.manual_seed(0)
    det = make_detector(
        "vae", crop=(0, 4, 0, 0), resize=(12, 12), epochs=1, val_fraction=0.4, progress=False
    ).fit(FRAMES[:100])
    graph = onnx.load_from_string(backends_module.quantize_onnx(backends_module.export_onnx(det)))
    ops = [node.op_type for node in graph.graph.node]
    assert ops.count("MatMulInteger") == 2
    assert ops.count("Gemm") + ops.count("MatMul") == 2  # μ and the decoder's first layer


def test_the_testbed_offers_exactly_the_monitors_backends() -> None:
    """The testbed declares the names without importing torch; they are the monitors'."""
    from deepguard.testbed.names import MONITOR_BACKENDS

    assert MONITOR_BACKENDS == BACKENDS
