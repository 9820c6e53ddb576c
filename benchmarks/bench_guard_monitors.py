"""The monitor rows of ``deepguard bench``: ``Monitor.step`` p50/p99 (ms), batched
``score_batch`` frames/s and the share of frames banded as the float32 torch monitor bands
them, per detector and scoring backend, each detector trained one epoch on synthetic road-like
frames.

Imported by :mod:`bench_guard` (this folder is on ``sys.path`` when it runs).
"""

from __future__ import annotations

import time
from typing import Any


def synthetic_frames(n: int, seed: int = 0) -> Any:
    """Road-like 96×96×3 uint8 frames: grass, a grey road band that drifts, noise."""
    import numpy as np

    rng = np.random.default_rng(seed)
    out = np.empty((n, 96, 96, 3), dtype=np.uint8)
    out[...] = (60, 160, 60)
    cols = np.arange(96)
    for i in range(n):
        out[i, :, np.abs(cols - (48 + 15 * np.sin(i / 40))) < 14] = (105, 105, 105)
    noise = rng.integers(-8, 9, size=out.shape)
    return np.clip(out.astype(np.int16) + noise, 0, 255).astype(np.uint8)


def monitor_backends() -> tuple[str, ...]:
    """The camera-monitor backends this machine can run (ONNX Runtime is an extra)."""
    from deepguard.monitors import BACKENDS, onnx_available

    return BACKENDS if onnx_available() else ("torch",)


def _monitor_row(mon: Any, frames: Any, steps: int, batch: int, reference: Any) -> dict:
    """``Monitor.step`` p50/p99 (ms), batched frames/s, and bands equal to ``reference``'s."""
    import numpy as np

    for frame in frames[:20]:
        mon.step(frame)
    mon.reset()
    lat = np.empty(steps)
    faults = 0
    for i in range(steps):
        t0 = time.perf_counter()
        faults += mon.step(frames[i]).fault
        lat[i] = time.perf_counter() - t0
    mon.score_batch(frames[:64])
    t0 = time.perf_counter()
    bands = mon.score_batch(frames[:batch]).bands
    fps = batch / (time.perf_counter() - t0)
    p50, p99 = np.percentile(lat * 1e3, [50, 99])
    return {
        "p50_ms": round(float(p50), 3),
        "p99_ms": round(float(p99), 3),
        "batch_frames_per_s": round(fps),
        "same_band_pct": round(100 * float(np.mean(bands == reference)), 2),
        "faults": int(faults),
    }


def bench_monitors(detectors: tuple[str, ...], steps: int, batch: int) -> dict[str, Any]:
    """Per detector and backend: ``Monitor.step`` p50/p99 (ms), batched frames/s and the
    share of frames banded as the float32 torch monitor bands them."""
    from deepguard.monitors import Monitor, make_detector
    from deepguard.specs import load_spec, shipped_spec_path

    spec = load_spec(shipped_spec_path("deepguard-calibrated"))
    frames = synthetic_frames(max(400, steps, batch))
    rows: dict[str, Any] = {}
    for name in detectors:
        t0 = time.perf_counter()
        det = make_detector(name, epochs=1, progress=False)
        det.fit(frames[:400])
        mon = Monitor.from_detector(det, spec, filter="ar")
        fit_s = time.perf_counter() - t0
        reference = mon.score_batch(frames[:batch]).bands
        for backend in monitor_backends():
            if backend != "torch" and det.window != 1:
                continue  # window detectors score on torch only
            row = _monitor_row(mon.use_backend(backend), frames, steps, batch, reference)
            rows[name if backend == "torch" else f"{name}/{backend}"] = row
        rows[name]["fit_s"] = round(fit_s, 1)
    return rows
