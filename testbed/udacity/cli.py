"""The Udacity bridge's commands: ``serve udacity``, ``train-udacity`` and ``replay-udacity``.

``deepguard train-udacity --data FOLDER --model dave2 --out DIR`` trains the ADS on a
simulator recording; ``deepguard monitor train FOLDER ...`` trains its monitor;
``deepguard serve udacity --ads DIR --monitor DIR --spec SPEC`` guards it in the simulator;
``deepguard replay-udacity --data FOLDER`` plays the simulator from a recording against a
running bridge and prints the round-trip latency. Importing this module loads neither numpy,
torch nor socketio; the handlers import what they need and check their inputs first (a
refusal is a ``DeepGuardError``: one line, exit code 2).

>>> import argparse
>>> parser = argparse.ArgumentParser(prog="deepguard")
>>> register(parser.add_subparsers(dest="command"))
>>> args = parser.parse_args(["serve", "udacity", "--ads", "a", "--monitor", "m", "--spec", "s"])
>>> args.port, args.func.__name__
(4567, 'cmd_serve')
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import time
from pathlib import Path
from typing import Any

from ..cli_drive import add_backend_options
from ..errors import TestbedError
from ..names import MODEL_NAMES

__all__ = ["cmd_replay", "cmd_serve", "cmd_train", "main", "register"]


def _plan(name_or_path: str, allow_unproved: bool = False) -> Any:
    """The compiled, proved guard of ``--spec`` (a shipped name or a YAML file); refused when
    it does not prove (unless ``--unproved``) or reads more than the camera's ``novelty`` (the
    bridge feeds one camera monitor)."""
    from ..cli import warn_unproved
    from ..guard_builder import camera_only
    from ..guards import load_guard

    plan = load_guard(name_or_path, allow_unproved=allow_unproved)
    plan = camera_only(plan, f"--spec {name_or_path} (serve udacity)")
    warn_unproved(plan)
    return plan


def _log_files(args: argparse.Namespace) -> tuple[Path, Path]:
    """The run CSV (``--log``, default ``runs/udacity/<time>.csv``) and the audit log
    (``--audit``, default the CSV's name with ``.audit.jsonl``), checked to be writable."""
    from ..cli import writable_file

    stamp = time.strftime("%Y%m%d-%H%M%S")
    log = writable_file(args.log or Path("runs/udacity") / f"{stamp}.csv", "--log")
    audit = writable_file(args.audit or log.with_suffix(".audit.jsonl"), "--audit")
    if audit.resolve() == log.resolve():
        raise TestbedError("--audit and --log must be different files")
    return log, audit


def _quiet_protocol_loggers() -> None:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    for name in ("socketio", "engineio", "socketio.server", "engineio.server"):
        logging.getLogger(name).setLevel(logging.WARNING)


def _bridge(args: argparse.Namespace, log: Path, audit_path: Path) -> Any:
    """Monitor, ADS, enforcer and logs of ``serve udacity`` (inputs checked first)."""
    import torch

    from deepguard.enforcer import AuditLog
    from deepguard.monitors import Monitor

    from ..guard_builder import GuardMonitors, build_guard
    from ..recording import RunRecorder
    from .bridge import BridgeConfig, UdacityBridge
    from .driver import ThrottleLaw, UdacityDriver

    plan = _plan(args.spec, args.unproved)
    config = BridgeConfig(max_laps=args.max_laps, speed_unit=args.speed_unit, track=args.track)
    throttle = ThrottleLaw(max_speed=args.max_speed, min_speed=args.min_speed)
    torch.set_num_threads(args.threads)
    monitor = Monitor.load(args.monitor, backend=args.monitor_backend)
    driver = UdacityDriver.load(args.ads, throttle, threads=args.threads)
    # the audit log is opened once the guard's monitors are ready (a refusal leaves no file)
    monitors = GuardMonitors(
        monitor,
        open_audit=lambda: AuditLog.open(audit_path),
        enforcer_backend=args.enforcer_backend,
    )
    guard = build_guard(plan, monitors)
    camera = guard.monitors.get("novelty", guard.monitor)
    recorder = RunRecorder(
        log,
        model=driver.name,
        detector=camera.detector.name,
        threshold=float(camera.bands.cuts[0]),
        track=args.track,
    )
    bridge = UdacityBridge(driver, camera, guard.enforcer, recorder=recorder, config=config)
    return bridge, guard.enforcer.audit


def cmd_serve(args: argparse.Namespace) -> int:
    """Guard an ADS in the Udacity simulator: serve its Socket.IO protocol on 127.0.0.1."""
    from .server import UdacityServer

    log, audit_path = _log_files(args)
    bridge, audit = _bridge(args, log, audit_path)
    _quiet_protocol_loggers()
    server = UdacityServer(bridge, port=args.port)

    def ready(port: int) -> None:
        where = {"listening": f"{server.host}:{port}", "log": str(log), "audit": str(audit_path)}
        print(json.dumps(where), flush=True)

    interrupted = False

    def on_signal(signum: int, frame: object) -> None:
        # Ctrl-C / SIGTERM end the serving loop between two frames. (A KeyboardInterrupt raised
        # inside a green thread would be swallowed by eventlet and leave the server running.)
        nonlocal interrupted
        interrupted = True
        server.request_stop()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        server.serve(duration=args.duration, ready=ready)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        bridge.close()
        audit.close()
    stopped = "interrupted" if interrupted else "done"
    print(json.dumps({"stopped": stopped, **bridge.stats.summary()}))
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    """Train an ADS on a Udacity recording (``driving_log.csv`` folder)."""
    from pydantic import ValidationError

    from ..cli import writable_folder
    from ..models import TrainConfig
    from .driver import train_udacity

    try:
        cfg = TrainConfig(
            epochs=args.epochs,
            batch_size=args.batch_size,
            seed=args.seed,
            threads=args.threads,
            max_samples=args.max_samples,
        )
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(map(str, first["loc"]))
        raise TestbedError(f"train-udacity: --{where.replace('_', '-')}: {first['msg']}") from None
    out = writable_folder(args.out, "--out")
    meta, stats = train_udacity(args.data, out, args.model, cfg, progress=not args.quiet)
    print(json.dumps({"ads": str(meta), "model": args.model, **stats}))
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    """Play the simulator from a recording against a running bridge; print the latency."""
    from .replay import recording_payloads, replay

    messages = list(recording_payloads(args.data, limit=args.limit))
    result = replay(args.port, messages, timeout=args.timeout, warmup=args.warmup)
    throttles = [float(r.data.get("throttle", "nan")) for r in result.replies if r.data]
    summary = {
        "frames": len(result.replies),
        "braked": sum(t < 0 for t in throttles),
        **{k: round(v, 3) for k, v in result.latency().items()},
    }
    print(json.dumps(summary))
    return 0


def _register_serve(subparsers: Any) -> None:
    p = subparsers.add_parser("serve", help="guard an ADS in an external simulator")
    targets = p.add_subparsers(dest="serve_target", metavar="SIMULATOR", required=True)
    s = targets.add_parser(
        "udacity",
        help="the Udacity simulator (SelfOracle / ThirdEye builds): Socket.IO on 127.0.0.1",
        description="Serve the Udacity simulator's Socket.IO protocol (Engine.IO 3) on "
        "127.0.0.1: per telemetry frame the ADS computes O, the monitor gives the verdict, "
        "the enforcer edits O into O', and O' is sent back as the steer event. Decisions go "
        "to the audit log (JSON lines), every frame to the run's CSV.",
    )
    s.add_argument("--ads", required=True, help="folder written by train-udacity")
    s.add_argument("--monitor", required=True, help="monitor folder (deepguard monitor train)")
    s.add_argument("--spec", required=True, help="guard spec: shipped name or YAML file")
    s.add_argument(
        "--unproved",
        action="store_true",
        help="serve the guard even if `deepguard check` rejects its spec (printed, audited)",
    )
    s.add_argument("--port", type=int, default=4567, help="port on 127.0.0.1 (4567)")
    s.add_argument("--log", default=None, help="run CSV (default runs/udacity/<time>.csv)")
    s.add_argument("--audit", default=None, help="audit log (default <log>.audit.jsonl)")
    s.add_argument("--track", default="", help="track name written to the run CSV")
    s.add_argument("--max-laps", type=int, default=2, help="laps before the build stops (2)")
    s.add_argument("--speed-unit", choices=("mph", "m/s"), default="mph")
    s.add_argument("--max-speed", type=float, default=30.0, help="throttle law's limit (30)")
    s.add_argument("--min-speed", type=float, default=10.0, help="its downhill limit (10)")
    s.add_argument("--threads", type=int, default=1, help="torch threads (1)")
    add_backend_options(s)
    s.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    s.set_defaults(func=cmd_serve)


def register(subparsers: Any) -> None:
    """Add ``serve udacity``, ``train-udacity`` and ``replay-udacity`` to ``subparsers``."""
    _register_serve(subparsers)
    t = subparsers.add_parser("train-udacity", help="train an ADS on a Udacity recording")
    t.add_argument("--data", required=True, help="folder with driving_log.csv and IMG/")
    t.add_argument("--model", choices=MODEL_NAMES, default="dave2")
    t.add_argument("--out", required=True, help="folder for the weights and udacity-ads.json")
    t.add_argument("--epochs", type=int, default=6)
    t.add_argument("--batch-size", type=int, default=64)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--threads", type=int, default=2)
    t.add_argument("--max-samples", type=int, default=None)
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=cmd_train)

    r = subparsers.add_parser(
        "replay-udacity", help="play the Udacity simulator from a recording against a bridge"
    )
    r.add_argument("--data", required=True, help="folder with driving_log.csv and IMG/")
    r.add_argument("--port", type=int, default=4567)
    r.add_argument("--limit", type=int, default=None, help="at most this many frames")
    r.add_argument("--warmup", type=int, default=5, help="first replies left out of the timing")
    r.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for a reply")
    r.set_defaults(func=cmd_replay)


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry point (``python -m deepguard.testbed.udacity.cli``); a refused input
    is one line on stderr and exit code 2."""
    from deepguard.specs import DeepGuardError
    from deepguard.specs.tool import run_standalone

    return run_standalone(register, argv, prog="deepguard", refused=(DeepGuardError, OSError))


if __name__ == "__main__":
    raise SystemExit(main())
