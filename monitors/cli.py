"""``deepguard monitor train|calibrate|score``: the monitors' command line.

``register(subparsers)`` adds the ``monitor`` command to an argparse sub-parser set; torch is
imported only when a command runs. Every command checks its inputs and output paths (``--spec``,
``--out``, option values) before it trains or scores anything; a problem raises a
``DeepGuardError`` subclass, printed as one line with exit code 2 (bad option values are argparse
errors, also exit 2). ``train`` and ``calibrate`` calibrate by the one policy of
:mod:`deepguard.monitors.policy`.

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
import os
from pathlib import Path
from typing import Any

from .detectors.registry import DETECTORS
from .errors import OutputError

__all__ = [
    "check_output_dir",
    "check_output_file",
    "cmd_calibrate",
    "cmd_score",
    "cmd_train",
    "main",
    "register",
]


def _spec(name_or_path: str) -> Any:
    from deepguard.specs import SHIPPED_SPECS, load_spec, shipped_spec_path

    if name_or_path in SHIPPED_SPECS:
        return load_spec(shipped_spec_path(name_or_path))
    return load_spec(Path(name_or_path))


def _hw(text: str) -> tuple[int, int] | None:
    """``HxW`` (e.g. ``42x48``) or ``none``, for argparse."""
    if text.strip().lower() == "none":
        return None
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected HxW (e.g. 42x48) or 'none', got {text!r}"
        ) from None
    if h < 1 or w < 1:
        raise argparse.ArgumentTypeError(f"height and width must be positive, got {text!r}")
    return h, w


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _rate(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a rate in (0, 1), got {text!r}") from None
    if not 0.0 < value < 1.0:
        raise argparse.ArgumentTypeError(f"expected a rate in (0, 1), got {text!r}")
    return value


def check_output_dir(path: str | os.PathLike[str]) -> Path:
    """A folder a monitor can be written to (existing or creatable); ``OutputError`` if a file
    is in the way or the nearest existing folder is not writable. Creates nothing.

    >>> check_output_dir("/dev/null")  # doctest: +IGNORE_EXCEPTION_DETAIL
    Traceback (most recent call last):
    ...
    deepguard.monitors.errors.OutputError: --out /dev/null exists and is not a folder
    """
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out {out} exists and is not a folder")
    existing = out
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"--out {out}: {existing} is not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"--out {out}: {existing} is not writable")
    return out


def check_output_file(path: str | os.PathLike[str]) -> Path:
    """A file path that can be written: its folder exists and is writable, and it is not a
    folder itself; ``OutputError`` otherwise."""
    out = Path(path)
    if out.is_dir():
        raise OutputError(f"--out {out} is a folder, not a file")
    folder = out.parent
    if not folder.is_dir():
        raise OutputError(f"--out {out}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"--out {out}: {folder} is not writable")
    return out


def _save(monitor: Any, out: Path) -> Path:
    try:
        return Path(monitor.save(out))
    except OSError as exc:
        raise OutputError(f"cannot write the monitor to {out}: {exc}") from None


def cmd_train(args: argparse.Namespace) -> int:
    """Train a detector on nominal frames, calibrate it, fit the filter, save a monitor."""
    import torch

    from .data import load_frames
    from .detectors import make_detector
    from .monitor import Monitor

    spec = _spec(args.spec)
    out = check_output_dir(args.out)
    torch.set_num_threads(args.threads)
    opts: dict[str, Any] = {
        "epochs": args.epochs,
        "seed": args.seed,
        "far": args.far,
        "batch_size": args.batch_size,
        "val_fraction": args.val_fraction,
        "crop": tuple(args.crop),
        "resize": args.resize,
    }
    frames = load_frames(args.data)
    opts["input_shape"] = tuple(int(v) for v in frames.shape[1:])
    det = make_detector(args.detector, progress=not args.quiet, **opts)
    det.fit(frames)
    mon = Monitor.from_detector(det, spec, filter=args.filter, horizon=args.horizon, mode=args.mode)
    saved = _save(mon, out)
    cal = mon.calibration
    summary = {
        "monitor": str(saved),
        "detector": det.name,
        "frames": len(frames),
        "threshold": det.threshold_,
        "theta": cal.threshold(det.config.far) if cal else None,
        "cuts": list(mon.bands.cuts),
        "ks_statistic": cal.ks_statistic if cal else None,
        "filter": mon.filter.meta().model_dump(),
    }
    print(json.dumps(summary, indent=2))
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Re-calibrate a saved monitor on nominal frames (Gamma fit, AR filter, FAR bands)."""
    import torch

    from .data import load_frames
    from .monitor import Monitor, frame_signal

    torch.set_num_threads(args.threads)
    mon = Monitor.load(args.monitor)
    if args.spec:
        mon.spec_bands = frame_signal(_spec(args.spec))
    out = check_output_dir(args.out or args.monitor)
    cal = mon.recalibrate(load_frames(args.data), far=args.far, refit_filter=not args.keep_filter)
    saved = _save(mon, out)
    summary = {"monitor": str(saved), "cuts": list(mon.bands.cuts), **cal.model_dump()}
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
    csv = check_output_file(args.out) if args.out else None
    res = mon.score_batch(load_frames(args.data))
    if csv is not None:
        try:
            _write_scores(csv, res, mon.bands)
        except OSError as exc:
            raise OutputError(f"cannot write {csv}: {exc}") from None
    scored = ~res.faults
    counts = {z: int(np.sum(res.bands[scored] == i)) for i, z in enumerate(mon.bands.zones)}
    summary = {
        "frames": len(res.errors),
        "faults": int(res.faults.sum()),
        "error_mean": float(np.mean(res.errors[scored])) if scored.any() else None,
        "flagged": float(np.mean(res.bands[scored] > 0)) if scored.any() else None,
        "bands": counts,
    }
    print(json.dumps(summary, indent=2))
    return 0


def _write_scores(path: Path, res: Any, bands: Any) -> None:
    """The per-frame CSV of ``monitor score`` (zone ``fault`` for a frame that was refused)."""
    with open(path, "w") as fh:
        fh.write("frame,error,score,band,zone\n")
        for i, (e, s, b, bad) in enumerate(zip(res.errors, res.scores, res.bands, res.faults)):
            zone = "fault" if bad else bands.zone_name(int(b))
            fh.write(f"{i},{e:.8g},{s:.8g},{b},{zone}\n")


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``monitor`` command (``train``, ``calibrate``, ``score``) to ``subparsers``."""
    p = subparsers.add_parser("monitor", help="train, calibrate and run frame monitors")
    sub = p.add_subparsers(dest="monitor_command", required=True)

    def common(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("data", help="frames: .npz/.npy, image folder or Udacity driving_log.csv")
        sp.add_argument(
            "--threads", type=_positive_int, default=2, help="torch threads (default 2)"
        )

    t = sub.add_parser("train", help="train a detector on nominal frames and save a monitor")
    common(t)
    t.add_argument("--detector", default="vae", choices=DETECTORS)
    t.add_argument("--out", required=True, help="monitor directory to write")
    t.add_argument("--spec", default="deepguard-calibrated", help="shipped spec name or YAML")
    t.add_argument("--epochs", type=_positive_int, default=30)
    t.add_argument("--batch-size", type=_positive_int, default=64)
    t.add_argument("--val-fraction", type=_rate, default=0.1)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--far", type=_rate, default=0.05, help="FAR of θ and of the calibration")
    t.add_argument("--crop", type=int, nargs=4, default=(0, 12, 0, 0), metavar=("T", "B", "L", "R"))
    t.add_argument("--resize", type=_hw, default="42x48", help="HxW after cropping, or 'none'")
    t.add_argument("--filter", default="ar", choices=("ar", "window_max", "none"))
    t.add_argument("--horizon", type=_positive_int, default=1, help="AR forecast horizon h")
    t.add_argument("--mode", default="max", choices=("max", "forecast"))
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=cmd_train)

    c = sub.add_parser("calibrate", help="re-calibrate a saved monitor on nominal frames")
    common(c)
    c.add_argument("--monitor", required=True)
    c.add_argument("--out", help="write here instead of updating --monitor in place")
    c.add_argument("--far", type=_rate, default=None)
    c.add_argument("--spec", default=None, help="re-resolve this spec's bands")
    c.add_argument("--keep-filter", action="store_true", help="do not refit the AR filter")
    c.set_defaults(func=cmd_calibrate)

    s = sub.add_parser("score", help="score frames with a saved monitor")
    common(s)
    s.add_argument("--monitor", required=True)
    s.add_argument("--out", help="CSV of per-frame error, score, band")
    s.set_defaults(func=cmd_score)
    return p


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry point (``python -m deepguard.monitors.cli monitor ...``)."""
    from deepguard.specs.tool import run_standalone

    return run_standalone(register, argv, prog="deepguard")


if __name__ == "__main__":
    raise SystemExit(main())
