"""Testbed sub-commands for the ``deepguard`` console script: ``collect``, ``train-ads``,
``drive``. Importing this module loads neither torch nor gymnasium.

>>> import argparse
>>> parser = argparse.ArgumentParser(prog="deepguard")
>>> register(parser.add_subparsers(dest="command"))
>>> args = parser.parse_args(["drive", "--model", "epoch", "--anomaly", "fog", "--steps", "10"])
>>> args.model, args.anomaly, args.steps
('epoch', 'fog', 10)
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

MODELS = ("dave2", "epoch", "chauffeur")


def _collect(args: argparse.Namespace) -> int:
    from .data import CollectConfig, collect, dataset_path

    seeds = tuple(range(args.first_seed, args.first_seed + args.tracks))
    cfg = CollectConfig(seeds=seeds, steps=args.steps, every=args.every, tag=args.tag)
    t0 = time.perf_counter()
    data = collect(cfg, cache=args.cache)
    print(
        json.dumps(
            {
                "dataset": str(dataset_path(args.tag, args.cache)),
                "frames": int(len(data["frames"])),
                "seconds": round(time.perf_counter() - t0, 1),
            }
        )
    )
    return 0


def _train(args: argparse.Namespace) -> int:
    from .data import load_dataset
    from .models import TrainConfig, model_path, train_ads

    cfg = TrainConfig(
        epochs=args.epochs,
        batch_size=args.batch_size,
        seed=args.seed,
        threads=args.threads,
        max_samples=args.max_samples,
    )
    _, stats = train_ads(args.model, load_dataset(args.tag, args.cache), cfg, cache=args.cache)
    print(json.dumps({"weights": str(model_path(args.model, args.cache)), **stats}))
    return 0


def _drive(args: argparse.Namespace) -> int:
    from .anomalies import AnomalyConfig, Ramp
    from .loop import DriveConfig, drive
    from .models import ADSDriver

    anomaly = AnomalyConfig(
        kind=args.anomaly,
        seed=args.anomaly_seed,
        ramp=Ramp(
            start=args.ramp_start,
            duration=args.ramp_steps,
            lo=args.intensity_from,
            hi=args.intensity,
        ),
    )
    cfg = DriveConfig(
        model=args.model,
        track=args.track,
        steps=args.steps,
        anomaly=anomaly,
        guarded=args.guarded,
        spec=args.spec,
        save_frames=args.save_frames,
        detector=args.detector or "",
        human_delay=args.human_delay,
    )
    monitor = enforcer = None
    if args.guarded:
        from .data import cache_dir

        mon_dir = (
            Path(args.monitor)
            if args.monitor
            else (cache_dir(args.cache) / f"monitor-{args.detector or 'vae'}")
        )
        if not mon_dir.exists():
            print(
                f"deepguard drive: --guarded needs a saved Monitor (--monitor DIR; {mon_dir} "
                "does not exist)",
                file=sys.stderr,
            )
            return 2
        from deepguard.enforcer import Enforcer, compile_spec
        from deepguard.monitors import Monitor
        from deepguard.specs import load_spec, shipped_spec_path

        monitor = Monitor.load(mon_dir)
        spec = load_spec(shipped_spec_path(args.spec))
        enforcer = Enforcer(compile_spec(spec), bands=monitor.bands)
    log = (
        Path(args.log)
        if args.log
        else Path(args.out)
        / (f"{args.model}-t{args.track}-{args.anomaly}-{'guarded' if args.guarded else 'raw'}.csv")
    )
    driver = ADSDriver.load(args.model, args.cache)
    res = drive(cfg, driver, monitor=monitor, enforcer=enforcer, log=log, progress=True)
    print(
        json.dumps(
            {
                "log": str(log),
                "steps": res.steps,
                "misbehaviours": len(res.misbehaviours),
                "crashes": res.crashes,
                "first_misbehaviour_step": res.misbehaviours[0].step if res.misbehaviours else None,
                "max_level": res.max_level,
                "handovers": res.handovers,
                "steps_per_second": round(res.steps_per_second, 1),
            }
        )
    )
    return 0


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cache", default=None, help="artifact cache (default runs/cache)")


def register(subparsers: Any) -> None:
    """Add ``collect``, ``train-ads`` and ``drive`` to an argparse sub-parser group.

    Each sub-command sets ``func`` (``args.func(args)`` returns the exit code).
    """
    p = subparsers.add_parser("collect", help="record nominal expert data (testbed)")
    _common(p)
    p.add_argument("--tracks", type=int, default=12)
    p.add_argument("--first-seed", type=int, default=1)
    p.add_argument("--steps", type=int, default=1300, help="steps per track")
    p.add_argument("--every", type=int, default=2, help="record every N-th frame")
    p.add_argument("--tag", default="default")
    p.set_defaults(func=_collect)

    p = subparsers.add_parser("train-ads", help="train an ADS model by behavioural cloning")
    _common(p)
    p.add_argument("--model", choices=MODELS, required=True)
    p.add_argument("--epochs", type=int, default=6)
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--max-samples", type=int, default=None)
    p.add_argument("--tag", default="default")
    p.set_defaults(func=_train)

    p = subparsers.add_parser("drive", help="one closed-loop run; writes a CSV log")
    _common(p)
    p.add_argument("--model", choices=MODELS, default="dave2")
    p.add_argument("--track", type=int, default=1000, help="track seed (unseen: >= 1000)")
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument(
        "--anomaly",
        default="none",
        help="none, rain, fog, snow, night, daynight or a+b combinations",
    )
    p.add_argument("--intensity", type=float, default=1.0, help="final intensity in [0, 1]")
    p.add_argument("--intensity-from", type=float, default=0.0)
    p.add_argument("--ramp-start", type=int, default=100)
    p.add_argument("--ramp-steps", type=int, default=300)
    p.add_argument("--anomaly-seed", type=int, default=0)
    p.add_argument("--guarded", action="store_true")
    p.add_argument(
        "--monitor",
        default=None,
        help="directory of a saved Monitor (default <cache>/monitor-<detector>)",
    )
    p.add_argument("--detector", default=None, help="detector name for the log")
    p.add_argument("--spec", default="deepguard-calibrated")
    p.add_argument("--human-delay", type=int, default=25)
    p.add_argument("--save-frames", action="store_true")
    p.add_argument("--out", default="runs/drive")
    p.add_argument("--log", default=None)
    p.set_defaults(func=_drive)


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry point (``python -m deepguard.testbed.cli``)."""
    parser = argparse.ArgumentParser(prog="deepguard-testbed")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
