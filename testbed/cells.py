"""A campaign's resumable store: every finished run ("cell") is kept under the output folder as
it completes, so a killed campaign restarted with the same command redoes none of them, and
``artifacts.json`` records which trained artifacts the cells were computed with. A cell being
driven holds ``started.json`` (the pid of the process driving it): a cell started but not done
was interrupted, or is running in a worker now.

>>> import tempfile
>>> store = CellStore(tempfile.mkdtemp())
>>> store.done("a/b"), store.mark("a/b", {"x": 1}), store.done("a/b"), store.summary("a/b")
(False, None, True, {'x': 1})
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .errors import TestbedError

#: The file of an output folder that records the artifacts' fingerprints.
ARTIFACTS_FILE = "artifacts.json"

#: The file of a cell that names the process driving it.
STARTED_FILE = "started.json"

#: The marker of a finished cell: its summary and its files' digests.
MARKER_FILE = "done.json"

#: The most bytes a marker may have (it lists a few files).
MAX_MARKER_BYTES = 1 << 20


def _to_stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _is_cell_file(path: Path) -> bool:
    """Whether ``path`` is one of a cell's results (a regular file; not its marker, its
    ``started.json`` or a file being written)."""
    return (
        path.name not in (MARKER_FILE, STARTED_FILE)
        and path.suffix != ".tmp"
        and stat.S_ISREG(path.lstat().st_mode)
    )


def _digest(path: Path) -> dict[str, Any]:
    """The sha256 and size of a file."""
    h = hashlib.sha256()
    size = 0
    with path.open("rb") as fh:
        while chunk := fh.read(1 << 20):
            h.update(chunk)
            size += len(chunk)
    return {"sha256": h.hexdigest(), "bytes": size}


def _check_cell(marker: Path) -> str | None:
    """What is wrong with the cell of ``marker`` (None: every file as recorded)."""
    try:
        info = marker.lstat()
        if not stat.S_ISREG(info.st_mode) or info.st_size > MAX_MARKER_BYTES:
            return f"{MARKER_FILE} is not a marker"
        files = json.loads(marker.read_text(encoding="utf-8"))["files"]
        for name, want in files.items():
            path = marker.parent / name
            if not path.is_file() or not _is_cell_file(path):
                return f"{name} is missing"
            size = path.stat().st_size
            if size != want["bytes"]:
                return f"{name} has {size} bytes, {want['bytes']} when the cell was done"
            if _digest(path)["sha256"] != want["sha256"]:
                return f"{name} changed since the cell was done (sha256 differs)"
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return f"{MARKER_FILE} is unreadable or lists no file digests (an older or damaged cell)"
    return None


class CellStore:
    """Finished cells of a campaign under ``root``: a cell is done once its marker
    (``done.json``, written last, atomically) exists and every file it lists still has the
    sha256 and size recorded there. A cell that fails the check is reported on ``warn`` (one
    line naming it; default: stderr), its marker removed, and it counts as not done, so that a
    resumed campaign computes it again."""

    def __init__(
        self, root: str | os.PathLike[str], warn: Callable[[str], None] | None = None
    ) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.warn = warn or _to_stderr

    def path(self, key: str) -> Path:
        """Folder for the artifacts of cell ``key`` (created)."""
        p = self.root / key
        p.mkdir(parents=True, exist_ok=True)
        return p

    def _marker(self, key: str) -> Path:
        return self.root / key / MARKER_FILE

    def done(self, key: str) -> bool:
        """Whether cell ``key`` finished and its files are those it finished with.

        >>> import tempfile
        >>> store = CellStore(tempfile.mkdtemp(), warn=print)
        >>> _ = store.path("a").joinpath("run.csv").write_text("frameId\\n0\\n1\\n")
        >>> store.mark("a", {}), store.done("a")
        (None, True)
        >>> _ = store.path("a").joinpath("run.csv").write_text("frameId\\n0\\n")
        >>> store.done("a"), store.done("a")
        cell a: run.csv has 10 bytes, 12 when the cell was done; computing the cell again
        (False, False)
        """
        marker = self._marker(key)
        if not marker.is_file():
            return False
        problem = _check_cell(marker)
        if problem is None:
            return True
        self.warn(f"cell {key}: {problem}; computing the cell again")
        marker.unlink(missing_ok=True)
        return False

    def mark(self, key: str, summary: dict[str, Any]) -> None:
        """Record cell ``key`` as finished: its summary and the sha256 and size of every file
        of its folder (written last, atomically: written, then renamed)."""
        marker = self._marker(key)
        marker.parent.mkdir(parents=True, exist_ok=True)
        files = {p.name: _digest(p) for p in sorted(marker.parent.iterdir()) if _is_cell_file(p)}
        record = {"summary": summary, "files": files}
        tmp = marker.with_suffix(".tmp")
        tmp.write_text(json.dumps(record, indent=1, default=float))
        tmp.replace(marker)

    def summary(self, key: str) -> dict[str, Any]:
        """What :meth:`mark` stored for ``key``."""
        return json.loads(self._marker(key).read_text())["summary"]

    def start(self, key: str) -> None:
        """Record that this process starts driving cell ``key`` (its pid, in ``started.json``;
        written atomically like the marker)."""
        started = self.path(key) / STARTED_FILE
        tmp = started.with_suffix(".tmp")
        tmp.write_text(json.dumps({"pid": os.getpid()}))
        tmp.replace(started)

    def running(self) -> dict[str, int]:
        """Cells started but not done, with the pid of the process that started them last.

        >>> import tempfile
        >>> store = CellStore(tempfile.mkdtemp())
        >>> store.start("a/b"), store.running() == {"a/b": os.getpid()}
        (None, True)
        >>> store.mark("a/b", {}), store.running()
        (None, {})
        """
        found = {}
        for started in self.root.rglob(STARTED_FILE):
            key = started.parent.relative_to(self.root).as_posix()
            if self._marker(key).is_file():  # done (checked when it is resumed, not here)
                continue
            try:
                found[key] = int(json.loads(started.read_text())["pid"])
            except (OSError, ValueError, KeyError):  # replaced while read: skip it this time
                continue
        return found


def artifact_fingerprint(module: Any, *extra: Any) -> str:
    """sha256 (16 hex digits) of a torch module's state and of ``extra`` values (cut points,
    filter coefficients): what the cells of a campaign were computed with.

    >>> import torch
    >>> net = torch.nn.Linear(2, 1)
    >>> a = artifact_fingerprint(net, (0.1, 0.2))
    >>> a == artifact_fingerprint(net, (0.1, 0.2)), a == artifact_fingerprint(net, (0.1, 0.3))
    (True, False)
    """
    h = hashlib.sha256()
    for name, tensor in sorted(module.state_dict().items()):
        h.update(name.encode())
        h.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    h.update(repr(extra).encode())
    return h.hexdigest()[:16]


def artifact_fingerprints(ads: str, driver: Any, monitors: dict[str, Any]) -> dict[str, str]:
    """What the cells of ``ads`` are computed with: the ADS (an
    :class:`~deepguard.testbed.models.ADSDriver`) and every monitor, by name."""
    prints = {f"ads {ads}": artifact_fingerprint(driver.model)}
    for name, mon in monitors.items():
        coefs = getattr(mon.filter, "coefs", None)
        prints[f"monitor {ads}/{name}"] = artifact_fingerprint(
            mon.detector.network, mon.bands.cuts, coefs
        )
    return prints


def check_artifacts(out: str | os.PathLike[str], fingerprints: dict[str, str]) -> None:
    """Refuse (:class:`TestbedError`) to resume ``out`` with other trained artifacts than those
    its cells came from; record the fingerprints of new ones.

    >>> import tempfile
    >>> out = tempfile.mkdtemp()
    >>> check_artifacts(out, {"ads dave2": "aaaa"})
    >>> try:
    ...     check_artifacts(out, {"ads dave2": "bbbb"})  # the ADS was retrained since
    ... except TestbedError as exc:
    ...     print("refused:", "computed with other ads dave2" in str(exc))
    refused: True
    """
    path = Path(out) / ARTIFACTS_FILE
    recorded = json.loads(path.read_text()) if path.is_file() else {}
    changed = sorted(k for k, v in fingerprints.items() if recorded.get(k, v) != v)
    if changed:
        raise TestbedError(
            f"{out} holds cells computed with other {', '.join(changed)} than the cache has now "
            "(retrained or another --cache): resume with the same cache, or use a fresh --out"
        )
    recorded.update(fingerprints)
    path.write_text(json.dumps(recorded, indent=1, sort_keys=True))
