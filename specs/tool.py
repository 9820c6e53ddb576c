"""What every DeepGuard entry point shares, at the lowest layer so that any package may use it:
the version, the exit codes, and :func:`run_standalone` (a plugin's commands without the
facade). The facade's ``deepguard.cli`` builds on it; nothing here imports a package above.

>>> EXIT_OK, EXIT_VIOLATED, EXIT_INVALID
(0, 1, 2)
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import Any

from .errors import DeepGuardError

__version__ = "0.1.0"

EXIT_OK, EXIT_VIOLATED, EXIT_INVALID = 0, 1, 2

__all__ = ["EXIT_INVALID", "EXIT_OK", "EXIT_VIOLATED", "__version__", "run_standalone"]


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
