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
- rotation by size (``max_bytes``, ``backups`` ≤ :data:`MAX_BACKUPS`), like
  :class:`logging.handlers.RotatingFileHandler`;
- one writer per path (a lock file, see :mod:`deepguard.enforcer.audit_sink`): a second
  :meth:`AuditLog.open` of a path, in this process or another, raises ``EnforcerError``;
  threads sharing one log are serialized (each record gets its own ``seq``, in file order);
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
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from pathlib import Path  # noqa: F401 - the doctests use it
from typing import IO, TYPE_CHECKING, Any, Literal

from .audit_sink import MAX_BACKUPS, JsonlSink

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

__all__ = [
    "DEFAULT_KEEP",
    "FSYNC_POLICIES",
    "MAX_BACKUPS",
    "MAX_REASON_CHARS",
    "AuditLog",
    "JsonlSink",
]

SinkErrorHandler = Callable[[BaseException, "Decision | None"], object]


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
        self._mutex = threading.RLock()  # threads sharing this log: one record at a time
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

        :meth:`close` (or leaving a ``with`` block) closes the file and frees the path. One
        writer per path: a path open in another log or process raises ``EnforcerError``
        (naming the holder's pid); ``backups`` above :data:`MAX_BACKUPS` raises ``ValueError``.

        >>> import tempfile
        >>> log = AuditLog.open(Path(tempfile.mkdtemp()) / "a.jsonl", max_bytes=1_000_000)
        >>> log.close()
        """
        sink = JsonlSink(path, max_bytes=max_bytes, backups=backups)
        try:
            log = cls(sink, keep=keep, fsync=fsync, on_sink_error=on_sink_error)
        except BaseException:
            sink.close()  # a refused option leaves the path free
            raise
        log._owns_sink = True
        return log

    def append(self, decision: Decision, escalated: bool = False) -> int:
        """Record ``decision`` (``escalated``: its level rose); returns its sequence number.

        Never raises: a sink failure is counted, kept and reported to ``on_sink_error``.
        Thread-safe (records are numbered and written one at a time).
        """
        with self._mutex:
            return self._append(decision, escalated)

    def _append(self, decision: Decision, escalated: bool) -> int:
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
        with self._mutex:
            return self._note(kind, fields)

    def _note(self, kind: str, fields: dict[str, Any]) -> int:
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
            with self._mutex:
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
