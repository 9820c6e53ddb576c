"""Low-FAR cut points of the vehicle signals (issue 22, item 2): Gamma, POT and empirical tails.

The quick demo's ADS (``deepguard.testbed.config.quick_demo_config()``, trained once into
``--cache``) drives ``--tracks`` nominal calibration tracks from ``--first`` on (each drive
cached on its own); the first half of the tracks is the training set, the second half the
held-out set. Each signal is scored per drive as the testbed scores it
(:func:`~deepguard.testbed.guards.stage_and_inputs`, a fresh :class:`SignalMonitor` per
drive) and :func:`~deepguard.monitors.tail.tail_report` gives, per tail method and FAR, the
cut fitted on the training drives (``calibrate_signal(..., tail=method)``, zero-inflated as
the guards calibrate), the empirical quantile of the training scores and the FAR measured on
the held-out drives. ``gamma`` is the shipped rule.

    python benchmarks/eval_tails.py --cache /tmp/h3/cache --tracks 40 [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

SIGNALS = ("cte", "drift_rate", "tlc", "heading", "oscillation")
FARS = (0.05, 0.01, 0.003, 0.001)


def driver_and_config(cache: Path) -> tuple[Any, Any]:
    """The quick demo's config and its ADS (trained into ``cache`` when missing)."""
    import torch

    from deepguard.testbed.artifacts import ensure_ads, ensure_dataset, load_ads
    from deepguard.testbed.config import quick_demo_config
    from deepguard.testbed.errors import ArtifactMissing

    torch.set_num_threads(1)  # light on the CPU: one thread drives
    cfg = quick_demo_config()
    ads = cfg.ads[0]
    try:
        return load_ads(ads, cfg, cache), cfg
    except ArtifactMissing:
        return ensure_ads(ads, ensure_dataset(cfg, cache, False), cfg, cache, False), cfg


def nominal_scores(
    tracks: list[int], signals: tuple[str, ...], cache: Path
) -> dict[str, list[Any]]:
    """Signal → per-drive score arrays (finite steps) of the ADS's nominal drives on
    ``tracks``, each drive cached on its own under ``cache``."""
    import numpy as np

    from deepguard.monitors.signals import SignalMonitor
    from deepguard.testbed.artifacts import ensure_nominal_drives
    from deepguard.testbed.guards import signal_scores, stage_and_inputs

    driver, cfg = driver_and_config(cache)
    out: dict[str, list[Any]] = {name: [] for name in signals}
    for track in tracks:
        one = cfg.model_copy(update={"calibration_tracks": (track,)})
        logs, frames = ensure_nominal_drives(cfg.ads[0], driver, one, cache, False)
        for name in signals:
            stage, inputs = stage_and_inputs(name, logs, frames, driver)
            for run in inputs:
                scores = signal_scores(SignalMonitor(stage, name=name), run)
                out[name].append(scores[np.isfinite(scores)])
        del frames
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=Path("/tmp/h3/cache"))
    parser.add_argument("--first", type=int, default=500, help="first calibration track")
    parser.add_argument("--tracks", type=int, default=40, help="nominal drives (half held out)")
    parser.add_argument("--signals", default=",".join(SIGNALS))
    parser.add_argument("--fars", default=",".join(map(str, FARS)))
    parser.add_argument("--json", type=Path, help="also write the reports as JSON")
    args = parser.parse_args(argv)

    import numpy as np

    from deepguard.monitors.tail_report import tail_report

    tracks = list(range(args.first, args.first + args.tracks))
    half = len(tracks) // 2
    signals = tuple(s for s in args.signals.split(",") if s)
    fars = [float(f) for f in args.fars.split(",")]
    t0 = time.perf_counter()
    runs = nominal_scores(tracks, signals, args.cache)
    print(
        f"# nominal drives: tracks {tracks[0]}-{tracks[half - 1]} train, "
        f"{tracks[half]}-{tracks[-1]} held out ({time.perf_counter() - t0:.0f} s)\n"
    )
    reports = {}
    for name in signals:
        train, held = np.concatenate(runs[name][:half]), np.concatenate(runs[name][half:])
        rep = tail_report(train, held, fars)
        reports[name] = rep.model_dump()
        ks = "—" if rep.gamma_ks is None else f"{rep.gamma_ks:.3f}"
        print(
            f"## {name}: {rep.n_train} training steps ({rep.positive_fraction:.3f} above 0), "
            f"{rep.n_held_out} held out; Gamma KS D {ks}\n"
        )
        print(rep.table() + "\n")
        refusals: dict[str, list[str]] = {}
        for r in rep.rows:
            if r.refused:
                refusals.setdefault(r.refused, []).append(f"{r.method}@{r.far:g}")
        for why, where in refusals.items():
            print(f"- refused ({', '.join(where)}): {why}")
        print()
    if args.json:
        args.json.write_text(json.dumps({"tracks": tracks, "reports": reports}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
