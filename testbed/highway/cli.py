"""``deepguard evaluate`` for a highway campaign: :func:`campaign_environment` peeks at a
campaign YAML's ``environment`` key (the CarRacing campaign model forbids the key, so
``deepguard.testbed.cli`` asks here first), :func:`evaluate_highway` runs it. Importing this
module loads neither highway-env nor torch.

>>> import tempfile, os
>>> with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
...     _ = f.write("environment: highway\\nname: x\\n")
>>> campaign_environment(f.name)
'highway'
>>> os.unlink(f.name)
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

__all__ = ["campaign_environment", "evaluate_highway"]


def campaign_environment(path: str) -> str | None:
    """The ``environment`` a campaign YAML names (``None``: none, or not a mapping; a file
    that cannot be read is left to the campaign loader's own error)."""
    import yaml

    try:
        raw = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError, UnicodeDecodeError):
        return None
    value = raw.get("environment") if isinstance(raw, dict) else None
    return value if isinstance(value, str) else None


def _check_options(args: argparse.Namespace) -> None:
    from deepguard.testbed.errors import TestbedError

    if getattr(args, "executor", "local") != "local":
        raise TestbedError("evaluate: a highway campaign runs in this process (no --executor ray)")
    if getattr(args, "monitor_backend", None) not in (None, "torch"):
        raise TestbedError("evaluate: a highway campaign scores its monitors with torch only")
    if (getattr(args, "workers", None) or 1) > 1:
        raise TestbedError("evaluate: a highway campaign drives its runs in one process")
    if getattr(args, "unproved", False):
        raise TestbedError("evaluate: a highway campaign runs proved guards only (no --unproved)")


def evaluate_highway(path: str, args: argparse.Namespace) -> int:
    """Run the highway campaign at ``path`` with ``evaluate``'s options (``--out``,
    ``--cache``, ``--guard``, ``--no-progress``) and print its headline."""
    from deepguard.testbed.cli_inputs import _cache, writable_folder

    from .config import load_highway_campaign

    _check_options(args)
    cfg = load_highway_campaign(path)
    if getattr(args, "guard", None):
        guards = tuple(dict.fromkeys((*cfg.guards, *args.guard)))
        cfg = type(cfg).model_validate({**cfg.model_dump(), "guards": guards})
    folder = writable_folder(args.out or Path("runs") / cfg.name, "--out")
    cache = _cache(args.cache)
    return _run(cfg, folder, cache, not args.no_progress)


def _run(cfg: Any, folder: Path, cache: Path, progress: bool) -> int:
    from .campaign import run_highway_campaign
    from .report import headline

    t0 = time.perf_counter()
    results = run_highway_campaign(cfg, folder, cache, progress=progress)
    print("\n".join(["", "Highway campaign", *headline(results)]))
    print(
        f"\nwrote {folder / 'report.md'} and {folder / 'results.json'} "
        f"in {time.perf_counter() - t0:.0f} s"
    )
    return 0
