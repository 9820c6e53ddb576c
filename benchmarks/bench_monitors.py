"""Latency and throughput of ``Monitor.step`` / ``score_batch`` for every detector.

Run: ``.venv/bin/python benchmarks/bench_monitors.py [--steps 2000] [--batch 4096] [--train]``.
96×96×3 uint8 frames, torch with 2 threads. Without ``--train`` the networks keep their seeded
initial weights (latency does not depend on the weight values); ``--train`` fits each detector
for one epoch on synthetic frames first. Targets (issue 3): p99 ≤ 2 ms for sae, dae, denoising
and vae; ≤ 5 ms for cae and lstm; batched ≥ 5,000 frames/s for vae.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
import torch

from deepguard.monitors import DETECTORS, ARFilter, Monitor, make_detector
from deepguard.specs import load_spec, shipped_spec_path

TARGET_P99_MS = {"sae": 2.0, "dae": 2.0, "denoising": 2.0, "vae": 2.0, "cae": 5.0, "lstm": 5.0}


def frames(n: int, seed: int = 0) -> np.ndarray:
    """Synthetic road-like 96×96×3 frames: grass, a grey road band that drifts, noise."""
    rng = np.random.default_rng(seed)
    out = np.empty((n, 96, 96, 3), dtype=np.uint8)
    out[...] = (60, 160, 60)
    cols = np.arange(96)
    for i in range(n):
        centre = 48 + 15 * np.sin(i / 40)
        road = np.abs(cols - centre) < 14
        out[i, :, road] = (105, 105, 105)
    noise = rng.integers(-8, 9, size=out.shape)
    return np.clip(out.astype(np.int16) + noise, 0, 255).astype(np.uint8)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--train", action="store_true")
    ap.add_argument("--detectors", nargs="*", default=list(DETECTORS))
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    spec = load_spec(shipped_spec_path("deepguard"))
    data = frames(max(args.steps, args.batch) + 200)
    print(
        f"torch {torch.__version__}, threads={torch.get_num_threads()}, "
        f"{platform.processor() or platform.machine()}, frames 96x96x3 uint8"
    )
    print(
        f"{'detector':<10} {'params':>9} {'p50 ms':>8} {'p99 ms':>8} {'target':>7} "
        f"{'batch f/s':>10}  ok"
    )
    for name in args.detectors:
        det = make_detector(name, epochs=1, progress=False)
        if args.train:
            det.fit(data[:1000])
        else:
            det.net_ = det.build()
        series = np.random.default_rng(1).gamma(4.0, 0.005, 500)
        mon = Monitor(det, spec, ARFilter.fit(series, maxlag=5, horizon=2, mode="max"))
        for f in data[:50]:
            mon.step(f)
        mon.reset()
        lat = np.empty(args.steps)
        for i in range(args.steps):
            t0 = time.perf_counter()
            v = mon.step(data[i])
            lat[i] = time.perf_counter() - t0
            assert not v.fault, v.reason
        batch = data[: args.batch]
        mon.score_batch(batch[:256])
        t0 = time.perf_counter()
        mon.score_batch(batch)
        fps = len(batch) / (time.perf_counter() - t0)
        p50, p99 = np.percentile(lat * 1e3, [50, 99])
        n_params = sum(p.numel() for p in det.net_.parameters())
        ok = p99 <= TARGET_P99_MS[name] and (name != "vae" or fps >= 5000)
        print(
            f"{name:<10} {n_params:>9,} {p50:>8.3f} {p99:>8.3f} {TARGET_P99_MS[name]:>7.1f} "
            f"{fps:>10,.0f}  {'yes' if ok else 'NO'}"
        )


if __name__ == "__main__":
    main()
