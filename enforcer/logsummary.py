"""Read back an audit log file (JSON lines) and summarise a run's interventions.

The reader never trusts the file: an unparseable line is counted and located, not fatal. It is
``final`` (torn by a crash: the last line of its session, i.e. of the file or just before a new
``open`` header) or not (damage). Sequence numbers are checked per session (a session starts
at each ``open`` header) and every gap is counted: a gap is a record the log acknowledged but
could not write (a sink failure) or a line lost afterwards. The files are streamed in bounded
memory (lines of at most :data:`MAX_LINE_BYTES`, bounded tables and lists); a FIFO, a device
or a folder is refused, as spec loading does.

>>> import json, tempfile
>>> from pathlib import Path
>>> path = Path(tempfile.mkdtemp()) / "audit.jsonl"
>>> rows = [{"kind": "open", "seq": 0}, {"kind": "decision", "seq": 1, "state": "L3", "level": 3,
...     "band": "B3", "fault": False, "intervened": True, "escalated": True, "reason": "B3",
...     "step": 4, "edit": {"handover": False}}, {"kind": "decision", "seq": 3}]
>>> _ = path.write_text("".join(json.dumps(r) + "\\n" for r in rows) + '{"kind": "deci')
>>> s = summarize_audit([path])
>>> s["decisions"], s["escalations"]["first"]["state"], s["gaps"]
(2, 'L3', [{'session': 1, 'missing_from': 2, 'missing_to': 2}])
>>> s["torn_lines"]
[{'file': 'audit.jsonl', 'line': 4, 'final': True}]
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
from collections import Counter
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO, Any

from .errors import EnforcerError
from .logrender import printable, render_summary

__all__ = [
    "audit_files",
    "json_safe",
    "parse_record",
    "printable",
    "read_audit",
    "render_summary",
    "summarize_audit",
]

#: Most reasons listed in a summary (the rest are summed up as "other").
TOP_REASONS = 12
#: Longest line read (bytes): a longer one is one unreadable line, skipped without holding it.
MAX_LINE_BYTES = 1 << 20
#: Most distinct values counted per table (state, band, reason, …); the rest count as "other".
MAX_KEYS = 1000
#: Longest value kept as a table key or in a moment (characters); longer ones are cut.
MAX_VALUE_CHARS = 200
#: Most located entries kept per list (gaps, unreadable lines, …); their counts cover all.
MAX_LISTED = 100
#: The table key that counts the values past :data:`MAX_KEYS`.
OTHER = "(other)"


def audit_files(path: str | os.PathLike[str], backups: bool = False) -> list[Path]:
    """``path``, preceded (oldest first) by its rotated backups ``path.N`` … ``path.1`` if asked
    (every ``path.<number>`` found, also past a missing one).

    >>> audit_files("/nonexistent/audit.jsonl", backups=True)
    [PosixPath('/nonexistent/audit.jsonl')]
    """
    path = Path(path)
    found: list[tuple[int, Path]] = []
    if backups:
        pattern = re.compile(re.escape(path.name) + r"\.([0-9]{1,9})")
        try:
            with os.scandir(path.parent) as entries:
                for entry in entries:
                    if match := pattern.fullmatch(entry.name):
                        found.append((int(match.group(1)), path.parent / entry.name))
        except OSError:
            pass  # no folder: only ``path`` (its own error comes when it is read)
    return [p for _, p in sorted(found, reverse=True)] + [path]


_KINDS = {stat.S_IFDIR: "a directory", stat.S_IFIFO: "a FIFO", stat.S_IFSOCK: "a socket"}
_KINDS |= {stat.S_IFCHR: "a character device", stat.S_IFBLK: "a block device"}


def _refuse_special(mode: int, path: Path) -> None:
    if not stat.S_ISREG(mode):
        kind = _KINDS.get(stat.S_IFMT(mode), "not a plain file")
        raise EnforcerError(
            f"{path} is not a regular file ({kind}): an audit log is a JSON-lines file"
        )


def _open_audit(path: Path) -> IO[bytes]:
    """``path`` opened for reading; :class:`EnforcerError` if it cannot be or is no plain file."""
    try:
        _refuse_special(os.stat(path).st_mode, path)
        # O_NONBLOCK: should the path turn into a FIFO after the stat, open does not wait
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
        handle = os.fdopen(fd, "rb")
        try:
            _refuse_special(os.fstat(fd).st_mode, path)
        except EnforcerError:
            handle.close()
            raise
        return handle
    except OSError as exc:
        raise EnforcerError(f"cannot read audit log {path}: {exc.strerror or exc}") from exc


def _lines(handle: IO[bytes]) -> Iterator[bytes | None]:
    """Each line of ``handle`` without its newline; ``None`` for one over :data:`MAX_LINE_BYTES`
    (skipped in chunks, never held whole)."""
    while line := handle.readline(MAX_LINE_BYTES + 1):
        if len(line) <= MAX_LINE_BYTES or line.endswith(b"\n"):
            yield line.removesuffix(b"\n")
            continue
        while (chunk := handle.readline(MAX_LINE_BYTES)) and not chunk.endswith(b"\n"):
            pass
        yield None


_DECODER = json.JSONDecoder()


def parse_record(line: bytes | None) -> dict[str, Any] | None:
    """The record of one line, or ``None``: not JSON, too deep, no object, no integer ``seq``.

    >>> parse_record(b'{"seq": 1}'), parse_record(b'{"a":' * 99_999), parse_record(b'{"seq": true}')
    ({'seq': 1}, None, None)
    """
    if line is None or not line.lstrip().startswith(b"{"):  # no object: no record (fast)
        return None
    try:
        record = _DECODER.decode(line.decode("utf-8"))
    except (ValueError, RecursionError):  # RecursionError: a deeply nested line
        return None
    if not isinstance(record, dict):
        return None
    seq = record.get("seq")
    return record if isinstance(seq, int) and not isinstance(seq, bool) else None


def read_audit(
    paths: Sequence[str | os.PathLike[str]],
) -> Iterator[tuple[Path, int, dict[str, Any] | None, bool]]:
    """(file, line number, record or ``None`` if unparseable, is the file's last line) per line,
    streamed (bounded memory); :class:`EnforcerError` for a file that cannot be read or is no
    plain file (a FIFO, a device, a directory)."""
    for raw_path in paths:
        path = Path(raw_path)
        with _open_audit(path) as handle:
            try:
                lines = _lines(handle)
                previous = next(lines, False)
                number = 0
                while previous is not False:
                    current = next(lines, False)
                    number += 1
                    yield path, number, parse_record(previous), current is False
                    previous = current
            except OSError as exc:
                raise EnforcerError(f"cannot read audit log {path}: {exc.strerror or exc}") from exc


def _key(value: object) -> str:
    text = str(value)
    return text if len(text) <= MAX_VALUE_CHARS else text[: MAX_VALUE_CHARS - 1] + "…"


def _count(counter: Counter[str], value: object) -> None:
    key = _key(value)
    counter[key if key in counter or len(counter) < MAX_KEYS else OTHER] += 1


def _listed(items: list[Any], item: Any) -> None:
    if len(items) < MAX_LISTED:
        items.append(item)


def json_safe(value: Any) -> Any:
    """``value`` with every non-finite float (NaN, ±Infinity: no JSON) as a string.

    >>> json_safe({"t": float("nan"), "x": [1.5, float("-inf")]})
    {'t': 'NaN', 'x': [1.5, '-Infinity']}
    """
    if isinstance(value, float) and not math.isfinite(value):
        return "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def _moment(record: dict[str, Any]) -> dict[str, Any]:
    keys = ("seq", "step", "state", "level", "band", "wall_time", "reason")
    plain = (int, float, type(None))  # anything else (a string, a list, …) as a cut string
    return {k: v if isinstance(v := record.get(k), plain) else _key(v) for k in keys}


class _Summary:
    """Accumulates the summary over the records of one or more files (bounded memory)."""

    def __init__(self) -> None:
        self.files: list[str] = []
        self.decisions = self.sessions = self.interventions = self.faults = self.records = 0
        self.runs = 0
        self.last_step: int | None = None
        self.by_state: Counter[str] = Counter()
        self.by_level: Counter[str] = Counter()
        self.by_band: Counter[str] = Counter()
        self.notes: Counter[str] = Counter()
        self.by_reason: Counter[str] = Counter()
        self.escalations = self.handovers = self.gap_count = self.backwards_count = 0
        self.escalation_first: dict[str, Any] | None = None
        self.escalation_last: dict[str, Any] | None = None
        self.handovers_first: list[dict[str, Any]] = []
        self.gaps: list[dict[str, int]] = []
        self.torn: list[dict[str, Any]] = []
        self.unreadable = self.damaged = 0
        self.backwards: list[dict[str, int]] = []
        self.expected: int | None = None
        self.handing_over = False
        self.first_time: float | None = None
        self.last_time: float | None = None

    def bad_line(self, where: dict[str, Any], final: bool) -> None:
        self.unreadable += 1
        self.damaged += not final
        _listed(self.torn, where | {"final": final})

    def _sequence(self, seq: int) -> None:
        if self.expected is not None and seq > self.expected:
            self.gap_count += 1
            _listed(
                self.gaps,
                {"session": self.sessions, "missing_from": self.expected, "missing_to": seq - 1},
            )
        elif self.expected is not None and seq < self.expected:
            self.backwards_count += 1
            _listed(
                self.backwards, {"session": self.sessions, "seq": seq, "after": self.expected - 1}
            )
        self.expected = seq + 1

    def _run(self, step: object) -> None:
        """Count runs: one starts at a session's first decision and wherever the step counter
        does not increase (the enforcer was reset: a bridge's new simulator connection, a new
        cell), since one run records at most one decision per step."""
        if not isinstance(step, int) or isinstance(step, bool):
            return
        if self.last_step is None or step <= self.last_step or self.runs == 0:
            self.runs += 1
        self.last_step = step

    def _moment(self, record: dict[str, Any]) -> dict[str, Any]:
        """A record's place: its :func:`_moment` fields, the session and the run."""
        return {**_moment(record), "session": self.sessions, "run": self.runs}

    def add(self, record: dict[str, Any]) -> None:
        self.records += 1
        if record.get("kind") == "open":
            self.sessions += 1
            self.expected, self.handing_over, self.last_step = 1, False, None
            return
        if self.sessions == 0:
            self.sessions = 1  # a file that starts mid-session (its head was rotated away)
        self._sequence(record["seq"])
        kind = record.get("kind", "decision")
        if kind != "decision":  # a note (e.g. an unproved guard run by choice)
            _count(self.notes, kind)
            return
        self.decisions += 1
        self._run(record.get("step"))
        _count(self.by_state, record.get("state"))
        _count(self.by_level, record.get("level"))
        _count(self.by_band, record.get("band"))
        _count(self.by_reason, record.get("reason"))
        self.interventions += bool(record.get("intervened"))
        self.faults += bool(record.get("fault"))
        if record.get("escalated"):
            self.escalations += 1
            self.escalation_last = self._moment(record)
            self.escalation_first = self.escalation_first or self.escalation_last
        edit = record.get("edit")
        handover = bool(edit.get("handover")) if isinstance(edit, dict) else False
        if handover and not self.handing_over:
            self.handovers += 1
            if len(self.handovers_first) < 5:
                self.handovers_first.append(self._moment(record))
        self.handing_over = handover
        stamp = record.get("wall_time")
        if isinstance(stamp, (int, float)) and not isinstance(stamp, bool) and math.isfinite(stamp):
            self.first_time = stamp if self.first_time is None else self.first_time
            self.last_time = stamp

    def result(self) -> dict[str, Any]:
        reasons = self.by_reason.most_common(TOP_REASONS)
        other = sum(self.by_reason.values()) - sum(n for _, n in reasons)
        return json_safe(
            {
                "files": self.files,
                "records": self.records,
                "sessions": self.sessions,
                "runs": self.runs,
                "decisions": self.decisions,
                "interventions": self.interventions,
                "faults": self.faults,
                "by_state": dict(self.by_state.most_common()),
                "by_level": dict(sorted(self.by_level.items())),
                "by_band": dict(self.by_band.most_common()),
                "by_reason": dict(reasons) | ({"(other reasons)": other} if other else {}),
                "escalations": {
                    "count": self.escalations,
                    "first": self.escalation_first,
                    "last": self.escalation_last,
                },
                "handovers": {"count": self.handovers, "first": self.handovers_first},
                "gaps": self.gaps,
                "gap_count": self.gap_count,
                "backwards": self.backwards,
                "backwards_count": self.backwards_count,
                "torn_lines": self.torn,
                "unreadable_lines": self.unreadable,
                "damaged_lines": self.damaged,
                "notes": dict(self.notes),
                "first_wall_time": self.first_time,
                "last_wall_time": self.last_time,
            }
        )


def summarize_audit(paths: Sequence[str | os.PathLike[str]]) -> dict[str, Any]:
    """The summary of the audit files ``paths`` (read in that order, streamed) as JSON data.

    Lists (``gaps``, ``torn_lines``, ``backwards``) hold the first :data:`MAX_LISTED` entries;
    their counts (``gap_count``, ``unreadable_lines``, ``backwards_count``) cover all.
    """
    summary = _Summary()
    summary.files = [_key(Path(p).name) for p in paths]
    pending: dict[str, Any] | None = None  # an unreadable line: torn if its session ends there
    for path, number, record, last in read_audit(paths):
        if pending is not None:  # torn by a crash if a new session's header follows it
            summary.bad_line(pending, final=record is not None and record.get("kind") == "open")
            pending = None
        if record is None:
            where = {"file": _key(path.name), "line": number}
            if last:
                summary.bad_line(where, final=True)
            else:
                pending = where
        else:
            summary.add(record)
    return summary.result()
