"""The checks every testbed command makes on its input before it works: writable output
paths, the artifact cache, configuration values as one line.

>>> import tempfile
>>> writable_folder(tempfile.mkdtemp(), "--out").is_dir()
True
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any, TypeVar

from .errors import TestbedError

_Config = TypeVar("_Config")


def writable_folder(path: str | os.PathLike[str], what: str) -> Path:
    """``path`` as a folder this command may create or write into; :class:`TestbedError`
    when it, or the nearest of its parents that exists, is a file or is not writable.

    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "f"
    >>> _ = f.write_text("")
    >>> try:
    ...     writable_folder(f / "out", "--out")
    ... except TestbedError as exc:
    ...     print(str(exc).endswith("f is a file, not a folder"))
    True
    """
    folder = Path(path)
    for existing in (folder, *folder.parents):
        if not existing.exists():
            continue
        if not existing.is_dir():
            raise TestbedError(f"{what} {folder}: {existing} is a file, not a folder")
        if not os.access(existing, os.W_OK):
            raise TestbedError(f"{what} {folder}: {existing} is not writable")
        break
    return folder


def writable_file(path: str | os.PathLike[str], what: str) -> Path:
    """``path`` as a file this command may write (its folder as :func:`writable_folder`)."""
    file = Path(path)
    if file.is_dir():
        raise TestbedError(f"{what} {file} is a folder, not a file")
    writable_folder(file.parent, what)
    return file


def _cache(path: str | None) -> Path:
    """The artifact cache (``--cache``, else the default), created and writable."""
    from .data import cache_dir

    return writable_folder(cache_dir(path), "--cache")


def _valid(config: type[_Config], what: str, /, **values: Any) -> _Config:
    """``config(**values)``, a pydantic ValidationError turned into one line."""
    from pydantic import ValidationError

    try:
        return config(**values)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(map(str, first["loc"])) or what
        message = str(first["msg"]).removeprefix("Value error, ")
        raise TestbedError(f"{what}: {where}: {message}") from None


def _cache_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cache", default=None, help="artifact cache (default runs/cache)")
