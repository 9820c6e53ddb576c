"""The testbed's commands for the ``deepguard`` console script: ``collect``, ``train-ads``,
``drive``, ``demo`` and ``evaluate``. Importing this module loads neither numpy, torch nor
gymnasium: the handlers import what they need.

Every handler checks its input first (campaign file, spec, output folders, configuration
values) and refuses a bad one with a :class:`~deepguard.testbed.errors.TestbedError` (or the
spec language's ``SpecError``) before anything is trained or driven; the ``deepguard`` facade
prints it as one line and exits 2.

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
import os
import time
from pathlib import Path
from typing import Any

from .cli_drive import add_monitor_backend_option, register_drive, warn_unproved
from .cli_inputs import _cache, _cache_option, _valid, writable_file, writable_folder
from .names import MODEL_NAMES

__all__ = [
    "campaign_argument",
    "main",
    "register",
    "warn_unproved",
    "writable_file",
    "writable_folder",
]


# --------------------------------------------------------------------------- collect, train
def _collect(args: argparse.Namespace) -> int:
    from .data import CollectConfig, collect, dataset_path

    seeds = tuple(range(args.first_seed, args.first_seed + args.tracks))
    cfg = _valid(
        CollectConfig, "collect", seeds=seeds, steps=args.steps, every=args.every, tag=args.tag
    )
    cache = _cache(args.cache)
    t0 = time.perf_counter()
    data = collect(cfg, cache=cache)
    summary = {
        "dataset": str(dataset_path(args.tag, cache)),
        "frames": int(len(data["frames"])),
        "seconds": round(time.perf_counter() - t0, 1),
    }
    print(json.dumps(summary))
    return 0


def _train(args: argparse.Namespace) -> int:
    from .data import load_dataset
    from .models import TrainConfig, model_path, train_ads

    cfg = _valid(
        TrainConfig,
        "train-ads",
        epochs=args.epochs,
        batch_size=args.batch_size,
        seed=args.seed,
        threads=args.threads,
        max_samples=args.max_samples,
    )
    cache = _cache(args.cache)
    _, stats = train_ads(args.model, load_dataset(args.tag, cache), cfg, cache=cache)
    print(json.dumps({"weights": str(model_path(args.model, cache)), **stats}))
    return 0


# --------------------------------------------------------------------------- demo, evaluate
def _print_tables(results: Any) -> None:
    from .report import T4_COLUMNS, markdown_table
    from .report_tables import SURVIVAL_COLUMNS, T5_COLUMNS

    print("\nTable 4 — prediction\n")
    print(markdown_table(results.table4, T4_COLUMNS))
    if results.table5:
        print("\nTable 5 — prevention (all anomalies; per anomaly in report.md)\n")
        print(markdown_table([r for r in results.table5 if r.anomaly == "all"], T5_COLUMNS))
    overall = [r for r in results.survival if r.anomaly == "all"]
    if overall:
        print("\nSurvival-aware prediction (negatives: nominal runs and survived anomalies)\n")
        print(markdown_table(overall, SURVIVAL_COLUMNS))


def _evaluate(cfg: Any, args: argparse.Namespace) -> int:
    from .evaluation import run_campaign
    from .executors import make_executor

    if getattr(args, "guard", None):  # the guards of --guard beside the campaign's own
        guards = tuple(dict.fromkeys((*cfg.guard_refs, *args.guard)))
        cfg = type(cfg).model_validate({**cfg.model_dump(), "guards": guards})
    if getattr(args, "unproved", False):
        cfg = type(cfg).model_validate({**cfg.model_dump(), "allow_unproved": True})
    if getattr(args, "monitor_backend", None):
        backend = {"monitor_backend": args.monitor_backend}
        cfg = type(cfg).model_validate({**cfg.model_dump(), **backend})

    executor = make_executor(args.executor, workers=args.workers, address=args.address)
    folder = writable_folder(args.out or Path("runs") / cfg.name, "--out")
    cache_path = _cache(args.cache)
    t0 = time.perf_counter()
    results = run_campaign(
        cfg, folder, cache=cache_path, progress=not args.no_progress, executor=executor
    )
    _print_tables(results)
    print(
        f"\nwrote {folder / 'report.md'}, {folder / 'results.json'} and plots "
        f"in {time.perf_counter() - t0:.0f} s"
    )
    return 0


def _demo(args: argparse.Namespace) -> int:
    from .config import demo_config, quick_demo_config

    cfg = quick_demo_config() if args.quick else demo_config()
    if args.workers is None and args.executor == "local" and not args.quick:
        # the full demo drives its cells on two processes where there are two cores
        args.workers = min(2, os.cpu_count() or 1)
    return _evaluate(cfg, args)


def campaign_argument(args: argparse.Namespace) -> str:
    """The campaign file of ``evaluate``: ``CAMPAIGN.yaml`` or ``--campaign CAMPAIGN.yaml``
    (both: the same file), refused in one line when neither or two different ones are given.

    >>> campaign_argument(argparse.Namespace(campaign_file="c.yaml", campaign=None))
    'c.yaml'
    """
    from .errors import TestbedError

    given = [c for c in (args.campaign_file, args.campaign) if c is not None]
    if not given:
        raise TestbedError("evaluate: name the campaign YAML: deepguard evaluate CAMPAIGN.yaml")
    if len(given) == 2 and given[0] != given[1]:
        raise TestbedError(
            f"evaluate: two campaigns given ({given[0]} and --campaign {given[1]}): name one"
        )
    return given[0]


def _evaluate_campaign(args: argparse.Namespace) -> int:
    from .config import load_campaign
    from .highway.cli import campaign_environment, evaluate_highway

    path = campaign_argument(args)
    if campaign_environment(path) == "highway":  # its own campaign model (docs/highway.md)
        return evaluate_highway(path, args)
    cfg = load_campaign(path)
    return _evaluate(cfg, args)


# --------------------------------------------------------------------------- the parsers
def _executor_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--executor",
        choices=("local", "ray"),
        default="local",
        help="who drives the cells: local processes (default) or a Ray cluster (ray extra)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="cells driven at once (local: default 1, in this process — `demo`: 2 processes "
        "where there are 2 cores; ray: default all CPUs)",
    )
    p.add_argument("--address", default=None, help="Ray cluster to join (default: start one)")
    p.add_argument(
        "--guard",
        action="append",
        default=[],
        metavar="SPEC",
        help="also evaluate this guard (a shipped spec name or a spec YAML path; repeatable)",
    )
    p.add_argument(
        "--unproved",
        action="store_true",
        help="evaluate guards even if `deepguard check` rejects their specs (printed, audited, "
        "listed in results.json meta.unproved_guards)",
    )
    p.add_argument("--no-progress", action="store_true")


def _register_data(sub: Any) -> None:
    p = sub.add_parser("collect", help="record nominal expert data (testbed)")
    _cache_option(p)
    p.add_argument("--tracks", type=int, default=12)
    p.add_argument("--first-seed", type=int, default=1)
    p.add_argument("--steps", type=int, default=1300, help="steps per track")
    p.add_argument("--every", type=int, default=2, help="record every N-th frame")
    p.add_argument("--tag", default="default")
    p.set_defaults(func=_collect)

    p = sub.add_parser("train-ads", help="train an ADS model by behavioural cloning")
    _cache_option(p)
    p.add_argument("--model", choices=MODEL_NAMES, required=True)
    p.add_argument("--epochs", type=int, default=6)
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--max-samples", type=int, default=None)
    p.add_argument("--tag", default="default")
    p.set_defaults(func=_train)


def _register_evaluation(sub: Any) -> None:
    p = sub.add_parser(
        "demo",
        help="end-to-end demo: train, calibrate, drive unguarded and guarded, report",
        description="Collect nominal data, train DAVE-2 and the default detectors, calibrate at "
        "FAR 0.05, drive unguarded and guarded runs on unseen tracks, and write report.md, "
        "results.json and plots. Trained artifacts are cached and reused.",
    )
    p.add_argument("--out", default=None, help="output folder (default runs/demo[-quick])")
    _cache_option(p)
    p.add_argument("--quick", action="store_true", help="reduced version (what CI runs)")
    _executor_options(p)
    add_monitor_backend_option(p, "the campaign's monitor_backend, torch")
    p.set_defaults(func=_demo)

    p = sub.add_parser(
        "evaluate",
        help="run (or resume) a campaign declared in YAML: ADS x detectors x anomalies x tracks",
    )
    p.add_argument("campaign_file", nargs="?", metavar="CAMPAIGN", help="campaign YAML")
    p.add_argument("--campaign", default=None, help="campaign YAML (the same as CAMPAIGN)")
    p.add_argument("--out", default=None, help="output folder (default runs/<campaign name>)")
    _cache_option(p)
    _executor_options(p)
    add_monitor_backend_option(p, "the campaign's monitor_backend, torch")
    p.set_defaults(func=_evaluate_campaign)


def register(subparsers: Any) -> None:
    """Add ``collect``, ``train-ads``, ``drive``, ``demo`` and ``evaluate`` to an argparse
    sub-parser group. Each sets ``func`` (``args.func(args)`` returns the exit code)."""
    _register_data(subparsers)
    register_drive(subparsers)
    _register_evaluation(subparsers)


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry point (``python -m deepguard.testbed.cli``); like the facade, a
    refused input is one line on stderr and exit code 2."""
    from deepguard.specs.tool import run_standalone

    return run_standalone(register, argv, prog="deepguard-testbed")


if __name__ == "__main__":
    raise SystemExit(main())
