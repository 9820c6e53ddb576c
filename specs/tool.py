"""What every DeepGuard entry point shares, at the lowest layer so that any package may use it:
the version, the exit codes, :func:`install_command` (the ``pip`` line an extra's hint
prints) and :func:`run_standalone` (a plugin's commands without the facade). The facade's
``deepguard.cli`` builds on it; nothing here imports a package above.

>>> EXIT_OK, EXIT_VIOLATED, EXIT_INVALID
(0, 1, 2)
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse

from .errors import DeepGuardError

__version__ = "0.1.0"

EXIT_OK, EXIT_VIOLATED, EXIT_INVALID = 0, 1, 2

__all__ = [
    "DISTRIBUTION",
    "EXIT_INVALID",
    "EXIT_OK",
    "EXIT_VIOLATED",
    "__version__",
    "install_command",
    "run_standalone",
]

#: The distribution's name (not on the package index: installed from a checkout or a wheel).
DISTRIBUTION = "deepguard-rt"


def source_checkout() -> Path | None:
    """The repository root this package runs from (an editable install or the source tree
    itself), or ``None`` for an installed wheel.

    >>> root = source_checkout()
    >>> root is None or (root / "pyproject.toml").is_file()
    True
    """
    root = Path(__file__).resolve().parent.parent  # specs/ lives at the repository's top level
    try:
        project = (root / "pyproject.toml").read_text(encoding="utf-8")
    except OSError:
        return None
    return root if f'name = "{DISTRIBUTION}"' in project else None


def _installed_from() -> str | None:
    """The wheel or folder pip installed the distribution from (PEP 610 ``direct_url.json``)."""
    from importlib import metadata

    try:
        text = metadata.distribution(DISTRIBUTION).read_text("direct_url.json")
        url = urlparse(json.loads(text)["url"]) if text else None
    except (metadata.PackageNotFoundError, ValueError, KeyError, TypeError, OSError):
        return None
    return unquote(url.path) if url is not None and url.scheme == "file" else None


def install_command(extra: str) -> str:
    """The ``pip`` command that adds ``extra`` to this installation.

    ``deepguard-rt`` is not on the package index: from a checkout the command installs the
    checkout (``.`` when it is the working directory) in editable mode; from a wheel, the same
    wheel with the extra.

    >>> cmd = install_command("udacity")
    >>> cmd.startswith("pip install") and cmd.endswith('[udacity]"')
    True
    """
    root = source_checkout()
    if root is not None:
        try:
            here = Path.cwd().resolve() == root
        except OSError:  # the working directory was removed
            here = False
        return f'pip install -e "{"." if here else root}[{extra}]"'
    source = _installed_from()
    if source is not None:
        editable = "-e " if os.path.isdir(source) else ""
        return f'pip install {editable}"{source}[{extra}]"'
    return f'pip install "{DISTRIBUTION}[{extra}]"'


def run_standalone(
    register: Callable[[Any], object],
    argv: Sequence[str] | None,
    prog: str = "deepguard",
    refused: tuple[type[BaseException], ...] = (DeepGuardError,),
) -> int:
    """A plugin's commands without the facade (``python -m deepguard.<package>.cli ...``): a
    ``refused`` error is one line on stderr and exit code 2 (the facade's
    :func:`deepguard.cli.main` also turns every other error into one line).

    >>> def register(sub):
    ...     sub.add_parser("hello").set_defaults(func=lambda args: EXIT_OK)
    >>> run_standalone(register, ["hello"])
    0
    >>> def refuse(args):
    ...     raise DeepGuardError("no")
    >>> def register(sub):
    ...     sub.add_parser("fail").set_defaults(func=refuse)
    >>> run_standalone(register, ["fail"]) == EXIT_INVALID  # "error: no" on stderr
    True
    """
    parser = argparse.ArgumentParser(prog=prog)
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except refused as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID
