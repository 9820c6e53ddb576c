"""The audit log's file: an append-only JSON-lines sink, rotated by size, one writer per path.

- one ``os.write`` per record (a killed process loses no record it acknowledged);
- one writer per path: a sink holds an exclusive lock (``flock``) on the lock file
  ``.NAME.lock`` beside ``NAME`` from construction to :meth:`JsonlSink.close`; a second sink
  on the same path — another :class:`~deepguard.enforcer.AuditLog` in this process or another
  process — is refused with an :class:`~deepguard.enforcer.EnforcerError` naming the path and
  the holder's pid (rotation by two writers would lose records: each renames the other's file);
- threads sharing one sink are serialized (appends and rotation under one lock); a process
  forked from the writer cannot write to it (refused; the parent keeps the path);
- rotation keeps at most :data:`MAX_BACKUPS` old files and renames only those that exist.

>>> import tempfile
>>> path = Path(tempfile.mkdtemp()) / "audit.jsonl"
>>> with JsonlSink(path) as sink:
...     try:
...         JsonlSink(path)
...     except EnforcerError as exc:
...         print(str(exc).split(" by ")[0].endswith("is already open for writing"))
True
"""

from __future__ import annotations

import errno
import os
import threading
from pathlib import Path

from .errors import EnforcerError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no lock, one writer per path is on the user
    fcntl = None  # type: ignore[assignment]

__all__ = ["MAX_BACKUPS", "JsonlSink", "lock_path"]

#: Most rotated files a sink keeps (more are refused: rotation renames each of them).
MAX_BACKUPS = 1000


def lock_path(path: str | os.PathLike[str]) -> Path:
    """The lock file of the audit file ``path`` (hidden, beside it; no ``path.N`` backup name).

    >>> lock_path("/runs/audit.jsonl").as_posix()
    '/runs/.audit.jsonl.lock'
    """
    path = Path(path)
    return path.with_name(f".{path.name}.lock")


class _PathLock:
    """An exclusive ``flock`` on :func:`lock_path` of one audit file, holding its pid."""

    def __init__(self, path: Path) -> None:
        self.path, self.lock = path, lock_path(path)
        self._fd: int | None = None
        self.pid = os.getpid()  # the holder (a forked child shares the lock, never owns it)

    def acquire(self) -> None:
        if self._fd is not None or fcntl is None:
            return
        for _ in range(100):  # retried only when the holder unlinked the file as we locked it
            fd = os.open(self.lock, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                holder = _read_pid(fd)
                os.close(fd)
                if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise
                raise EnforcerError(
                    f"audit log {self.path} is already open for writing by pid {holder}"
                    f"{' (this process)' if holder == str(os.getpid()) else ''}; one writer per "
                    f"audit file (lock file {self.lock}): close that log or use another path"
                ) from None
            try:
                same = os.stat(self.lock).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
                self._fd, self.pid = fd, os.getpid()
                return
            os.close(fd)
        raise EnforcerError(f"cannot lock audit log {self.path} ({self.lock} keeps changing)")

    def release(self) -> None:
        fd, self._fd = self._fd, None
        if fd is not None:
            try:
                if self.pid == os.getpid():  # still ours: unlinked before the unlock
                    self.lock.unlink(missing_ok=True)
            finally:
                os.close(fd)

    def __del__(self) -> None:  # a sink dropped unclosed: its lock goes with it
        fd, self._fd = self._fd, None
        if fd is not None:
            os.close(fd)


def _read_pid(fd: int) -> str:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        text = ""
    return text if text.isdigit() else "unknown"


class JsonlSink:
    """An append-only JSON-lines file written with one ``os.write`` per record, rotated by size.

    ``write_record(line, durable)`` writes a complete line (``fsync`` when ``durable``). With
    ``max_bytes``, a record that would take the file past it first moves ``path`` to
    ``path.1`` (``path.1`` to ``path.2``, …, keeping ``backups`` old files, at most
    :data:`MAX_BACKUPS`). A file left with a torn last line by a crash gets a newline first, so
    new records never join the fragment. One writer per path (see the module docstring): a
    second sink on ``path`` raises :class:`~deepguard.enforcer.EnforcerError`.

    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "audit.jsonl"
    >>> with JsonlSink(path) as sink:
    ...     sink.write_record('{"seq": 1}\\n', durable=True)
    >>> path.read_text()
    '{"seq": 1}\\n'
    """

    def __init__(
        self, path: str | os.PathLike[str], max_bytes: int | None = None, backups: int = 3
    ):
        if max_bytes is not None and max_bytes <= 0:
            raise ValueError(f"max_bytes must be positive, got {max_bytes}")
        if not 0 <= backups <= MAX_BACKUPS:
            raise ValueError(f"backups must be in 0..{MAX_BACKUPS}, got {backups}")
        self.path = Path(path)
        self.max_bytes = max_bytes
        self.backups = backups
        self._fd: int | None = None
        self._size = 0
        self._torn = False
        self._mutex = threading.Lock()
        self._lock = _PathLock(self.path)
        self._present = 0  # backups path.1 … path.N that exist (known: rotation renames only them)
        self._open()
        while self._present < backups and self._backup(self._present + 1).exists():
            self._present += 1

    def _backup(self, k: int) -> Path:
        return self.path.with_name(f"{self.path.name}.{k}")

    def _open(self) -> None:
        self._lock.acquire()
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        size = os.fstat(fd).st_size
        if size:  # end a torn line left by a crash, so that it stays a line of its own
            with open(self.path, "rb") as handle:
                handle.seek(size - 1)
                if handle.read(1) != b"\n":
                    size += os.write(fd, b"\n")
        self._fd, self._size = fd, size

    def _write_all(self, data: bytes) -> None:
        if self._fd is None:
            self._open()
        if self._torn:  # a failed write left part of a line: end it before the next record
            data = b"\n" + data
        view = memoryview(data)
        try:
            while view:  # one call for a regular file; the loop only guards against short writes
                n = os.write(self._fd, view)  # type: ignore[arg-type]
                view = view[n:]
                self._size += n
                self._torn = bool(view)
        except BaseException:
            self._torn = self._torn or len(view) < len(data)
            raise

    def write_record(self, line: str, durable: bool = False) -> None:
        """Write one complete line; ``fsync`` it when ``durable``. In a process forked from the
        writer: :class:`~deepguard.enforcer.EnforcerError` (a second writer on the path)."""
        data = line.encode("utf-8")
        if self._lock.pid != os.getpid():
            raise EnforcerError(
                f"audit log {self.path} belongs to pid {self._lock.pid}: a forked process "
                "cannot write to it (one writer per audit file; open another path)"
            )
        with self._mutex:
            limit = self.max_bytes
            if limit is not None and self._size and self._size + len(data) > limit:
                self._rotate()
            self._write_all(data)
            if durable:
                os.fsync(self._fd)  # type: ignore[arg-type]

    def rotate(self) -> None:
        """Close the file, shift the backups (``path.1`` is the newest) and start a new one."""
        with self._mutex:
            self._rotate()

    def _rotate(self) -> None:
        self._close_file()
        if self.backups == 0:
            self.path.unlink(missing_ok=True)
        else:
            for k in range(min(self._present, self.backups - 1), 0, -1):
                try:
                    self._backup(k).replace(self._backup(k + 1))
                except FileNotFoundError:  # removed by hand since: nothing to keep
                    pass
            if self.path.exists():
                self.path.replace(self._backup(1))
                self._present = min(self._present + 1, self.backups)
        self._open()

    def fileno(self) -> int:
        """The file descriptor of the current file."""
        with self._mutex:
            if self._fd is None:
                self._open()
            return self._fd  # type: ignore[return-value]

    def _close_file(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            try:
                os.fsync(fd)
            finally:
                os.close(fd)

    def close(self) -> None:
        """Force the file to disk, close it and release the path (writing again reopens it)."""
        with self._mutex:
            try:
                self._close_file()
            finally:
                self._lock.release()

    def __enter__(self) -> JsonlSink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
