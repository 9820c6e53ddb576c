"""``deepguard demo`` and ``deepguard evaluate`` (registered by the facade's CLI).

No torch or gymnasium at import time: the handlers import what they need.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any


def register(sub: Any) -> None:
    """Add the ``demo`` and ``evaluate`` commands to an argparse sub-parser set."""
    p = sub.add_parser(
        "demo",
        help="end-to-end demo: train, calibrate, drive unguarded and guarded, report",
        description="Collect nominal data, train DAVE-2 and the default detectors, calibrate at "
        "FAR 0.05, drive unguarded and guarded runs on unseen tracks, and write report.md, "
        "results.json and plots. Trained artifacts are cached and reused.",
    )
    p.add_argument("--out", default=None, help="output folder (default runs/demo[-quick])")
    p.add_argument("--cache", default=None, help="artifact cache (default runs/cache)")
    p.add_argument("--quick", action="store_true", help="reduced version (what CI runs)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser(
        "evaluate",
        help="run (or resume) a campaign declared in YAML: ADS x detectors x anomalies x tracks",
    )
    p.add_argument("--campaign", required=True, help="campaign YAML")
    p.add_argument("--out", default=None, help="output folder (default runs/<campaign name>)")
    p.add_argument("--cache", default=None)
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_evaluate)


def _print_tables(results: dict[str, Any]) -> None:
    from .report import T4_COLUMNS, T5_COLUMNS, markdown_table

    print("\nTable 4 — prediction\n")
    print(markdown_table(results["table4"], T4_COLUMNS))
    if results["table5"]:
        print("\nTable 5 — prevention\n")
        print(markdown_table(results["table5"], T5_COLUMNS))


def _run(cfg: Any, out: str | None, cache: str | None, progress: bool) -> int:
    from .evaluation import run_campaign

    folder = Path(out or Path("runs") / cfg.name)
    t0 = time.perf_counter()
    results = run_campaign(cfg, folder, cache=cache, progress=progress)
    _print_tables(results)
    print(
        f"\nwrote {folder / 'report.md'}, {folder / 'results.json'} and plots "
        f"in {time.perf_counter() - t0:.0f} s"
    )
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """The main job."""
    from .evaluation import demo_config, quick_demo_config

    cfg = quick_demo_config() if args.quick else demo_config()
    return _run(cfg, args.out, args.cache, not args.no_progress)


def cmd_evaluate(args: argparse.Namespace) -> int:
    """A campaign from YAML; resumable."""
    from .evaluation import load_campaign

    return _run(load_campaign(args.campaign), args.out, args.cache, not args.no_progress)
