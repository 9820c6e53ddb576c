"""The audit log: every intervention, state change and fault the enforcer decided.

In memory the log keeps the most recent ``keep`` decisions plus running counters; with a sink
it also writes every record as one JSON line, durably:

- each record carries a sequence number (``seq``: 1, 2, 3, … without gaps for one log; the
  ``open`` header a log writes first has ``seq`` 0), the wall-clock time (``wall_time``, Unix
  seconds) and the monotonic clock (``monotonic``, seconds), and ``escalated`` (the level rose);
- each record is handed to the operating system before :meth:`AuditLog.append` returns, in one
  ``write`` (a :class:`JsonlSink`): a killed process loses no record it acknowledged, and a torn
  (partial) final line can only be a record whose ``append`` never returned;
- ``fsync`` policy: ``"events"`` (default) forces to disk every escalation, every hand-over
  request and every fault onset (the first faulted step after a clean one: a dead camera that
  faults every step does not stall the control loop on the disk each step), ``"every"`` forces
  every record, ``"never"`` leaves it to the OS;
- rotation by size (``max_bytes``, ``backups``), like :class:`logging.handlers.RotatingFileHandler`;
- a failing sink never costs a decision: :meth:`AuditLog.append` never raises; the failure is
  counted in ``sink_failures``, kept in ``last_sink_error`` and passed to ``on_sink_error``, the
  record stays in memory, and the lost line shows as a gap in the file's ``seq`` numbers.

>>> log = AuditLog()
>>> len(log), log.last_seq
(0, 0)
"""

from __future__ import annotations

import io
import json
import os
import time
from collections import deque
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from .runtime import Decision

FsyncPolicy = Literal["events", "every", "never"]
FSYNC_POLICIES: tuple[str, ...] = ("events", "every", "never")

#: Records kept in memory by default (about 3 MB); the counters cover every record.
DEFAULT_KEEP = 10_000

#: Longest ``reason`` written to a sink; longer ones are cut and end with ``…``.
MAX_REASON_CHARS = 500

#: Version of the JSON-lines record layout (in the ``open`` header).
FORMAT_VERSION = 1

SinkErrorHandler = Callable[[BaseException, "Decision | None"], object]


class JsonlSink:
    """An append-only JSON-lines file written with one ``os.write`` per record, rotated by size.

    ``write_record(line, durable)`` writes a complete line (``fsync`` when ``durable``). With
    ``max_bytes``, a record that would take the file past it first moves ``path`` to
    ``path.1`` (``path.1`` to ``path.2``, …, keeping ``backups`` old files). A file left with a
    torn last line by a crash gets a newline first, so new records never join the fragment.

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
        if backups < 0:
            raise ValueError(f"backups must be >= 0, got {backups}")
        self.path = Path(path)
        self.max_bytes = max_bytes
        self.backups = backups
        self._fd: int | None = None
        self._size = 0
        self._torn = False
        self._open()

    def _open(self) -> None:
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
        """Write one complete line; ``fsync`` it when ``durable``."""
        data = line.encode("utf-8")
        if self.max_bytes is not None and self._size and self._size + len(data) > self.max_bytes:
            self.rotate()
        self._write_all(data)
        if durable:
            os.fsync(self._fd)  # type: ignore[arg-type]

    def rotate(self) -> None:
        """Close the file, shift the backups (``path.1`` is the newest) and start a new one."""
        self.close()
        if self.backups == 0:
            self.path.unlink(missing_ok=True)
        else:
            for k in range(self.backups - 1, 0, -1):
                older = self.path.with_name(f"{self.path.name}.{k}")
                if older.exists():
                    older.replace(self.path.with_name(f"{self.path.name}.{k + 1}"))
            if self.path.exists():
                self.path.replace(self.path.with_name(f"{self.path.name}.1"))
        self._open()

    def fileno(self) -> int:
        """The file descriptor of the current file."""
        if self._fd is None:
            self._open()
        return self._fd  # type: ignore[return-value]

    def close(self) -> None:
        """Force the file to disk and close it (writing again reopens it)."""
        if self._fd is not None:
            fd, self._fd = self._fd, None
            try:
                os.fsync(fd)
            finally:
                os.close(fd)

    def __enter__(self) -> JsonlSink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class AuditLog:
    """The record of the decisions that matter, in memory (bounded) and, with a sink, on disk.

    A decision is recorded when the enforcer edits the command or raises a flag, when the state
    changes, or when the input was faulty. ``records`` holds the most recent ``keep`` of them
    (``None``: all); the counters (``last_seq``, ``intervention_count``, ``fault_count``,
    ``escalation_count``, ``handover_count``) cover every record. ``sink`` is a
    :class:`JsonlSink` (see :meth:`open`) or any text file (flushed after each record; there a
    long line may be torn by a crash). See the module docstring for the durability contract.

    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "audit.jsonl"
    >>> with AuditLog.open(path) as log:
    ...     log.sink_failures
    0
    >>> json.loads(path.read_text().splitlines()[0])["kind"]
    'open'
    """

    def __init__(
        self,
        sink: JsonlSink | IO[str] | None = None,
        *,
        keep: int | None = DEFAULT_KEEP,
        fsync: FsyncPolicy = "events",
        on_sink_error: SinkErrorHandler | None = None,
    ) -> None:
        if fsync not in FSYNC_POLICIES:
            raise ValueError(f"fsync must be one of {FSYNC_POLICIES}, got {fsync!r}")
        if keep is not None and keep < 0:
            raise ValueError(f"keep must be >= 0 or None, got {keep}")
        self.records: deque[Decision] = deque(maxlen=keep)
        #: the records of :meth:`note` (not decisions)
        self.notes: list[dict[str, Any]] = []
        self.sink = sink
        self.fsync: FsyncPolicy = fsync
        self.on_sink_error = on_sink_error
        self.last_seq = 0
        self.intervention_count = 0
        self.fault_count = 0
        self.escalation_count = 0
        self.handover_count = 0
        self.sink_failures = 0
        self.last_sink_error: BaseException | None = None
        self._owns_sink = False
        self._faulted = False
        self._handing_over = False
        if sink is not None:
            header = {
                "kind": "open",
                "seq": 0,
                "wall_time": time.time(),
                "monotonic": time.monotonic(),
                "pid": os.getpid(),
                "format": FORMAT_VERSION,
                "fsync": fsync,
            }
            self._write(json.dumps(header) + "\n", durable=fsync != "never", decision=None)

    @classmethod
    def open(
        cls,
        path: str | os.PathLike[str],
        *,
        max_bytes: int | None = None,
        backups: int = 3,
        keep: int | None = DEFAULT_KEEP,
        fsync: FsyncPolicy = "events",
        on_sink_error: SinkErrorHandler | None = None,
    ) -> AuditLog:
        """An audit log streaming to the JSON-lines file ``path`` (appended to, rotated by size).

        :meth:`close` (or leaving a ``with`` block) closes the file.

        >>> import tempfile
        >>> log = AuditLog.open(Path(tempfile.mkdtemp()) / "a.jsonl", max_bytes=1_000_000)
        >>> log.close()
        """
        log = cls(
            JsonlSink(path, max_bytes=max_bytes, backups=backups),
            keep=keep,
            fsync=fsync,
            on_sink_error=on_sink_error,
        )
        log._owns_sink = True
        return log

    def append(self, decision: Decision, escalated: bool = False) -> int:
        """Record ``decision`` (``escalated``: its level rose); returns its sequence number.

        Never raises: a sink failure is counted, kept and reported to ``on_sink_error``.
        """
        seq = self.last_seq = self.last_seq + 1
        self.records.append(decision)
        fault, edit, intervened = decision[5], decision[7], decision[8]
        if intervened:
            self.intervention_count += 1
        event = escalated  # an escalation, a fault onset or a hand-over request
        if fault:
            self.fault_count += 1
            event = event or not self._faulted
        if fault is not self._faulted:
            self._faulted = bool(fault)
        if edit.handover is not self._handing_over:
            self._handing_over = handover = bool(edit.handover)
            if handover:
                self.handover_count += 1
                event = True
        if escalated:
            self.escalation_count += 1
        if self.sink is not None:
            policy = self.fsync
            durable = policy == "every" or (policy == "events" and event)
            try:
                line = self._line(seq, decision, escalated)
            except Exception as exc:  # noqa: BLE001 - never into the control loop
                self._failed(exc, decision)
            else:
                self._write(line, durable, decision)
        return seq

    def note(self, kind: str, **fields: Any) -> int:
        """Record an event that is not a decision (``kind``, e.g. ``unproved``: a guard that
        was not proved runs by the user's explicit choice); kept in :attr:`notes`. Never
        raises; returns its sequence number.

        >>> log = AuditLog()
        >>> log.note("unproved", spec="mine", violated=["transparency"]), log.notes[0]["kind"]
        (1, 'unproved')
        """
        seq = self.last_seq = self.last_seq + 1
        record = {"kind": kind, "seq": seq, "wall_time": time.time(), **fields}
        self.notes.append(record)
        if self.sink is not None:
            try:
                line = json.dumps(record, default=str) + "\n"
            except Exception as exc:  # noqa: BLE001 - never into the control loop
                self._failed(exc, None)
            else:
                self._write(line, self.fsync != "never", None)
        return seq

    @staticmethod
    def _line(seq: int, decision: Decision, escalated: bool) -> str:
        record: dict[str, Any] = {
            "kind": "decision",
            "seq": seq,
            "wall_time": time.time(),
            "monotonic": time.monotonic(),
            "escalated": escalated,
        }
        record.update(decision.to_dict())
        reason = record["reason"]
        if len(reason) > MAX_REASON_CHARS:
            record["reason"] = reason[: MAX_REASON_CHARS - 1] + "…"
        return json.dumps(record) + "\n"

    def _write(self, line: str, durable: bool, decision: Decision | None) -> None:
        sink = self.sink
        try:
            if isinstance(sink, JsonlSink):
                sink.write_record(line, durable)
            else:
                sink.write(line)  # type: ignore[union-attr]
                sink.flush()  # type: ignore[union-attr]
                if durable:
                    try:
                        fd = sink.fileno()  # type: ignore[union-attr]
                    except (AttributeError, io.UnsupportedOperation):
                        return  # an in-memory stream: nothing to force to disk
                    os.fsync(fd)
        except Exception as exc:  # noqa: BLE001 - never into the control loop
            self._failed(exc, decision)

    def _failed(self, exc: BaseException, decision: Decision | None) -> None:
        self.sink_failures += 1
        self.last_sink_error = exc
        if self.on_sink_error is not None:
            try:
                self.on_sink_error(exc, decision)
            except Exception:  # noqa: BLE001, S110 - the handler's own failure is not the loop's
                pass

    def close(self) -> None:
        """Close the sink if this log opened it (:meth:`open`); a given sink is left open."""
        if self._owns_sink and isinstance(self.sink, JsonlSink):
            try:
                self.sink.close()
            except OSError as exc:
                self._failed(exc, None)

    def __enter__(self) -> AuditLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def clear(self) -> None:
        """Forget the records kept in memory (counters, sequence and sink are unaffected)."""
        self.records.clear()

    def interventions(self) -> list[Decision]:
        """Records in memory whose edit changed the command or raised a flag."""
        return [d for d in self.records if d.intervened]

    def to_dicts(self) -> list[dict[str, Any]]:
        """The records in memory as plain dictionaries (JSON-ready)."""
        return [d.to_dict() for d in self.records]

    def counters(self) -> dict[str, int]:
        """Every counter, over all records (not only those still in memory).

        >>> AuditLog().counters()["records"]
        0
        """
        return {
            "records": self.last_seq,
            "in_memory": len(self.records),
            "interventions": self.intervention_count,
            "faults": self.fault_count,
            "escalations": self.escalation_count,
            "handovers": self.handover_count,
            "sink_failures": self.sink_failures,
        }

    def __len__(self) -> int:
        return len(self.records)

    def __iter__(self) -> Iterator[Decision]:
        return iter(self.records)
