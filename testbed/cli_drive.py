"""The ``drive`` command: one closed-loop run of an ADS, unguarded or guarded by a proved spec
fed by a saved camera monitor; writes a CSV log.

>>> import argparse
>>> parser = argparse.ArgumentParser(prog="deepguard")
>>> register_drive(parser.add_subparsers(dest="command"))
>>> args = parser.parse_args(["drive", "--model", "dave2", "--guarded", "--unproved"])
>>> args.guarded, args.unproved
(True, True)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from .cli_inputs import _cache, _cache_option, _valid, writable_file
from .errors import TestbedError
from .names import MODEL_NAMES, MONITOR_BACKENDS


def _drive_config(args: argparse.Namespace) -> Any:
    from deepguard.specs import shipped_spec_path

    from .anomalies import AnomalyConfig, Ramp
    from .guard_builder import camera_only
    from .guards import load_guard
    from .loop import DriveConfig

    shipped_spec_path(args.spec)  # unknown: SpecError naming the shipped ones
    if args.guarded:  # one saved monitor feeds the camera's novelty only; the spec must prove
        plan = load_guard(args.spec, allow_unproved=args.unproved)
        camera_only(plan, f"drive --guarded --spec {args.spec}")
        warn_unproved(plan)
    ramp = _valid(
        Ramp,
        "--ramp-start/--ramp-steps/--intensity-from/--intensity",
        start=args.ramp_start,
        duration=args.ramp_steps,
        lo=args.intensity_from,
        hi=args.intensity,
    )
    anomaly = _valid(
        AnomalyConfig, "--anomaly", kind=args.anomaly, seed=args.anomaly_seed, ramp=ramp
    )
    return _valid(
        DriveConfig,
        "drive",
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


def _monitor_folder(args: argparse.Namespace, cache: Path) -> Path:
    folder = Path(args.monitor) if args.monitor else cache / f"monitor-{args.detector or 'vae'}"
    if not folder.is_dir():
        raise TestbedError(
            f"--guarded needs a saved Monitor (--monitor DIR; {folder} does not exist)"
        )
    return folder


def _guard(monitor_dir: Path, args: argparse.Namespace) -> Any:
    """The guard of ``--spec`` fed by the saved monitor (:func:`~.guard_builder.guard_of_spec`),
    on the backends the options name."""
    from deepguard.monitors import Monitor

    from .guard_builder import guard_of_spec

    return guard_of_spec(
        args.spec,
        Monitor.load(monitor_dir, backend=args.monitor_backend),
        allow_unproved=args.unproved,
        enforcer_backend=args.enforcer_backend,
    )


def add_monitor_backend_option(p: argparse.ArgumentParser, default: str) -> None:
    """``--monitor-backend`` (the choices of the campaign key ``monitor_backend``); ``default``
    says what an absent option means."""
    p.add_argument(
        "--monitor-backend",
        choices=MONITOR_BACKENDS,
        default=None,
        help=f"who scores the camera frames (default: {default}); the onnx ones need "
        'pip install -e ".[onnx]"',
    )


def add_backend_options(p: argparse.ArgumentParser) -> None:
    """``--monitor-backend`` and ``--enforcer-backend`` (``drive`` and ``serve udacity``)."""
    add_monitor_backend_option(p, "the saved monitor's")
    p.add_argument(
        "--enforcer-backend",
        choices=("python", "c"),
        default="python",
        help="the Python enforcer or the generated C one behind the same API (needs a C "
        "compiler and Python's headers)",
    )


def warn_unproved(plan: Any) -> None:
    """Print one line on stderr when ``plan`` runs unproved (``--unproved``)."""
    if plan.unproved:
        print(
            f"warning: guard {plan.name!r} is not proved ({plan.unproved}); it runs because "
            "--unproved was given",
            file=sys.stderr,
        )


def _drive(args: argparse.Namespace) -> int:
    from .loop import drive
    from .models import ADSDriver

    cfg = _drive_config(args)
    cache = _cache(args.cache)
    monitor_dir = _monitor_folder(args, cache) if args.guarded else None
    kind = "guarded" if args.guarded else "raw"
    default_log = Path(args.out) / f"{args.model}-t{args.track}-{args.anomaly}-{kind}.csv"
    log = writable_file(args.log or default_log, "--log")
    guard = _guard(monitor_dir, args) if monitor_dir else None
    driver = ADSDriver.load(args.model, cache)
    res = drive(cfg, driver, guard, log=log, progress=True)
    first = res.misbehaviours[0].step if res.misbehaviours else None
    summary = {
        "log": str(log),
        "steps": res.steps,
        "misbehaviours": len(res.misbehaviours),
        "crashes": res.crashes,
        "first_misbehaviour_step": first,
        "max_level": res.max_level,
        "handovers": res.handovers,
        "steps_per_second": round(res.steps_per_second, 1),
    }
    print(json.dumps(summary))
    return 0


def register_drive(sub: Any) -> None:
    """Add the ``drive`` command to ``sub``."""
    p = sub.add_parser("drive", help="one closed-loop run; writes a CSV log")
    _cache_option(p)
    p.add_argument("--model", choices=MODEL_NAMES, default="dave2")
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
    p.add_argument(
        "--unproved",
        action="store_true",
        help="run the guard even if `deepguard check` rejects its spec (printed, audited)",
    )
    add_backend_options(p)
    p.add_argument("--human-delay", type=int, default=25)
    p.add_argument("--save-frames", action="store_true")
    p.add_argument("--out", default="runs/drive")
    p.add_argument("--log", default=None)
    p.set_defaults(func=_drive)
