"""``deepguard monitor train|calibrate|score``: the monitors' command line.

``register(subparsers)`` adds the ``monitor`` command to an argparse sub-parser set; torch is
imported only when a command runs.

>>> import argparse
>>> parser = argparse.ArgumentParser(prog="deepguard")
>>> _ = register(parser.add_subparsers(dest="command"))
>>> args = parser.parse_args(["monitor", "score", "--monitor", "m", "frames.npz"])
>>> args.monitor_command, args.func.__name__
('score', 'cmd_score')
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

__all__ = ["cmd_calibrate", "cmd_score", "cmd_train", "main", "register"]


def _spec(name_or_path: str) -> Any:
    from deepguard.specs import SHIPPED_SPECS, load_spec, shipped_spec_path

    if name_or_path in SHIPPED_SPECS:
        return load_spec(shipped_spec_path(name_or_path))
    return load_spec(name_or_path)


def _hw(text: str | None) -> tuple[int, int] | None:
    if text is None or text.lower() == "none":
        return None
    h, w = (int(v) for v in text.lower().split("x"))
    return h, w


def cmd_train(args: argparse.Namespace) -> int:
    """Train a detector on nominal frames, calibrate it, fit the filter, save a monitor."""
    import torch

    from .data import load_frames
    from .detectors import make_detector
    from .monitor import Monitor

    torch.set_num_threads(args.threads)
    frames = load_frames(args.data)
    opts: dict[str, Any] = {
        "epochs": args.epochs,
        "seed": args.seed,
        "far": args.far,
        "batch_size": args.batch_size,
        "val_fraction": args.val_fraction,
        "crop": tuple(args.crop),
        "resize": _hw(args.resize),
    }
    det = make_detector(args.detector, progress=not args.quiet, **opts)
    det.fit(frames)
    mon = Monitor.from_detector(
        det, _spec(args.spec), filter=args.filter, horizon=args.horizon, mode=args.mode
    )
    out = mon.save(args.out)
    cal = det.calibration_
    print(
        json.dumps(
            {
                "monitor": str(out),
                "detector": det.name,
                "frames": len(frames),
                "threshold": det.threshold_,
                "cuts": list(mon.bands.cuts),
                "ks_statistic": cal.ks_statistic if cal else None,
                "filter": mon.filter.meta().model_dump(),
            },
            indent=2,
        )
    )
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Re-calibrate a saved monitor on nominal frames (Gamma fit, AR filter, FAR bands)."""
    import torch

    from .data import load_frames
    from .monitor import Monitor

    torch.set_num_threads(args.threads)
    mon = Monitor.load(args.monitor)
    if args.spec:
        mon.spec_bands = _spec(args.spec).bands
    cal = mon.recalibrate(load_frames(args.data), far=args.far, refit_filter=not args.keep_filter)
    out = mon.save(args.out or args.monitor)
    summary = {"monitor": str(out), "cuts": list(mon.bands.cuts), **cal.model_dump()}
    print(json.dumps(summary, indent=2))
    return 0


def cmd_score(args: argparse.Namespace) -> int:
    """Score frames with a saved monitor; print a summary, optionally write a CSV."""
    import numpy as np
    import torch

    from .data import load_frames
    from .monitor import Monitor

    torch.set_num_threads(args.threads)
    mon = Monitor.load(args.monitor)
    res = mon.score_batch(load_frames(args.data))
    if args.out:
        with open(args.out, "w") as fh:
            fh.write("frame,error,score,band,zone\n")
            for i, (e, s, b) in enumerate(zip(res.errors, res.scores, res.bands)):
                fh.write(f"{i},{e:.8g},{s:.8g},{b},{mon.bands.zone_name(int(b))}\n")
    counts = {z: int(np.sum(res.bands == i)) for i, z in enumerate(mon.bands.zones)}
    summary = {
        "frames": len(res.errors),
        "error_mean": float(np.mean(res.errors)) if len(res.errors) else None,
        "flagged": float(np.mean(res.bands > 0)) if len(res.errors) else None,
        "bands": counts,
    }
    print(json.dumps(summary, indent=2))
    return 0


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``monitor`` command (``train``, ``calibrate``, ``score``) to ``subparsers``."""
    p = subparsers.add_parser("monitor", help="train, calibrate and run frame monitors")
    sub = p.add_subparsers(dest="monitor_command", required=True)

    def common(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("data", help="frames: .npz/.npy, image folder or Udacity driving_log.csv")
        sp.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")

    t = sub.add_parser("train", help="train a detector on nominal frames and save a monitor")
    common(t)
    t.add_argument("--detector", default="vae", choices=DETECTOR_NAMES)
    t.add_argument("--out", required=True, help="monitor directory to write")
    t.add_argument("--spec", default="deepguard-calibrated", help="shipped spec name or YAML")
    t.add_argument("--epochs", type=int, default=30)
    t.add_argument("--batch-size", type=int, default=64)
    t.add_argument("--val-fraction", type=float, default=0.1)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--far", type=float, default=0.05, help="FAR of the detector's threshold_")
    t.add_argument("--crop", type=int, nargs=4, default=(0, 12, 0, 0), metavar=("T", "B", "L", "R"))
    t.add_argument("--resize", default="42x48", help="HxW after cropping, or 'none'")
    t.add_argument("--filter", default="ar", choices=("ar", "window_max", "none"))
    t.add_argument("--horizon", type=int, default=1, help="AR forecast horizon h")
    t.add_argument("--mode", default="max", choices=("max", "forecast"))
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=cmd_train)

    c = sub.add_parser("calibrate", help="re-calibrate a saved monitor on nominal frames")
    common(c)
    c.add_argument("--monitor", required=True)
    c.add_argument("--out", help="write here instead of updating --monitor in place")
    c.add_argument("--far", type=float, default=None)
    c.add_argument("--spec", default=None, help="re-resolve this spec's bands")
    c.add_argument("--keep-filter", action="store_true", help="do not refit the AR filter")
    c.set_defaults(func=cmd_calibrate)

    s = sub.add_parser("score", help="score frames with a saved monitor")
    common(s)
    s.add_argument("--monitor", required=True)
    s.add_argument("--out", help="CSV of per-frame error, score, band")
    s.set_defaults(func=cmd_score)
    return p


DETECTOR_NAMES = ("sae", "dae", "denoising", "vae", "cae", "lstm")


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry point (``python -m deepguard.monitors.cli monitor ...``)."""
    from deepguard.specs import DeepGuardError

    parser = argparse.ArgumentParser(prog="deepguard")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except DeepGuardError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
