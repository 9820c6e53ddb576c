"""Loop speed: unguarded vs guarded closed-loop steps per second with an ADS, side by side.

Unguarded: CarRacing step + anomaly injection + ADS inference + requirement checks. Guarded adds the
monitor (a small detector trained here on cached nominal frames, or an untrained one with
``--untrained``) and the enforcer. Runs alternate (A B A B …) so both see the same machine
load; the figure is the median per-run speed.

    .venv/bin/python benchmarks/bench_loop.py --model dave2 --steps 600 --repeats 3
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time


def main(argv: list[str] | None = None) -> int:
    from deepguard.monitors import DETECTORS
    from deepguard.testbed.names import MODEL_NAMES

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", choices=MODEL_NAMES, default="dave2")
    p.add_argument("--steps", type=int, default=600)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--track", type=int, default=1000)
    p.add_argument("--detector", choices=DETECTORS, default="vae")
    p.add_argument("--anomaly", default="none")
    p.add_argument("--cache", default=None)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--monitor", default=None, help="load a saved Monitor instead of training")
    p.add_argument(
        "--untrained",
        action="store_true",
        help="random ADS weights / no detector training (speed only)",
    )
    args = p.parse_args(argv)

    import numpy as np
    import torch

    torch.set_num_threads(args.threads)
    from deepguard.enforcer import Enforcer, compile_spec
    from deepguard.monitors import Monitor, make_detector
    from deepguard.specs import load_spec, shipped_spec_path
    from deepguard.testbed.anomalies import AnomalyConfig
    from deepguard.testbed.data import load_dataset
    from deepguard.testbed.loop import DriveConfig, drive
    from deepguard.testbed.models import ADSDriver, build_model

    driver = (
        ADSDriver(build_model(args.model), args.model)
        if args.untrained
        else ADSDriver.load(args.model, args.cache)
    )
    spec = load_spec(shipped_spec_path("deepguard-calibrated"))
    if args.monitor:
        frames = None
    elif args.untrained:
        frames = np.random.default_rng(0).integers(0, 255, (256, 96, 96, 3), dtype=np.uint8)
    else:
        frames = load_dataset(cache=args.cache)["frames"][::4][:2000]
    t0 = time.perf_counter()
    if args.monitor:
        monitor = Monitor.load(args.monitor)
    else:
        det = make_detector(args.detector, epochs=1 if args.untrained else 3, progress=False)
        det.fit(frames)
        monitor = Monitor.from_detector(det, spec, filter="ar")
    fit_s = time.perf_counter() - t0
    torch.set_num_threads(args.threads)
    enforcer = Enforcer(compile_spec(spec), bands=monitor.bands)
    anomaly = AnomalyConfig(kind=args.anomaly)
    raw, guarded = [], []
    for _ in range(args.repeats):
        r = drive(DriveConfig(track=args.track, steps=args.steps, anomaly=anomaly), driver)
        raw.append(r.steps_per_second)
        g = drive(
            DriveConfig(track=args.track, steps=args.steps, anomaly=anomaly, guarded=True),
            driver,
            monitor,
            enforcer,
        )
        guarded.append(g.steps_per_second)
    out = {
        "model": args.model,
        "detector": args.detector,
        "steps": args.steps,
        "repeats": args.repeats,
        "threads": args.threads,
        "unguarded_sps": round(statistics.median(raw), 1),
        "guarded_sps": round(statistics.median(guarded), 1),
        "ratio": round(statistics.median(guarded) / statistics.median(raw), 3),
        "unguarded_runs": [round(x, 1) for x in raw],
        "guarded_runs": [round(x, 1) for x in guarded],
        "detector_fit_s": round(fit_s, 1),
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
