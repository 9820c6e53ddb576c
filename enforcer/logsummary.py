"""Read back an audit log file (JSON lines) and summarise a run's interventions.

The reader never trusts the file: an unparseable line is counted and located, not fatal. It is
``final`` (torn by a crash: the last line of its session, i.e. of the file or just before a new
``open`` header) or not (damage). Sequence numbers are checked per session (a session starts
at each ``open`` header) and every gap is listed: a gap is a record the log acknowledged but
could not write (a sink failure) or a line lost afterwards.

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
import os
from collections import Counter
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from .errors import EnforcerError

#: Most reasons listed in a summary (the rest are summed up as "other").
TOP_REASONS = 12


def audit_files(path: str | os.PathLike[str], backups: bool = False) -> list[Path]:
    """``path``, preceded (oldest first) by its rotated backups ``path.N`` … ``path.1`` if asked.

    >>> audit_files("/nonexistent/audit.jsonl", backups=True)
    [PosixPath('/nonexistent/audit.jsonl')]
    """
    path = Path(path)
    found = []
    if backups:
        k = 1
        while path.with_name(f"{path.name}.{k}").exists():
            found.append(path.with_name(f"{path.name}.{k}"))
            k += 1
    return [*reversed(found), path]


def read_audit(
    paths: Sequence[str | os.PathLike[str]],
) -> Iterator[tuple[Path, int, dict[str, Any] | None, bool]]:
    """(file, line number, record or ``None`` if unparseable, is the file's last line) per line."""
    for raw_path in paths:
        path = Path(raw_path)
        try:
            lines = path.read_bytes().split(b"\n")
        except OSError as exc:
            raise EnforcerError(f"cannot read audit log {path}: {exc.strerror or exc}") from exc
        if lines and lines[-1] == b"":
            lines.pop()
        for number, line in enumerate(lines, 1):
            try:
                record = json.loads(line)
                if not isinstance(record, dict) or not isinstance(record.get("seq"), int):
                    record = None
            except ValueError:
                record = None
            yield path, number, record, number == len(lines)


def _moment(record: dict[str, Any]) -> dict[str, Any]:
    keys = ("seq", "step", "state", "level", "band", "wall_time", "reason")
    return {k: record.get(k) for k in keys}


class _Summary:
    """Accumulates the summary over the records of one or more files."""

    def __init__(self) -> None:
        self.files: list[str] = []
        self.decisions = self.sessions = self.interventions = self.faults = 0
        self.by_state: Counter[str] = Counter()
        self.by_level: Counter[str] = Counter()
        self.by_band: Counter[str] = Counter()
        self.notes: Counter[str] = Counter()
        self.by_reason: Counter[str] = Counter()
        self.escalations: list[dict[str, Any]] = []
        self.handovers: list[dict[str, Any]] = []
        self.gaps: list[dict[str, int]] = []
        self.torn: list[dict[str, Any]] = []
        self.backwards: list[dict[str, int]] = []
        self.expected: int | None = None
        self.handing_over = False
        self.first_time: float | None = None
        self.last_time: float | None = None

    def add(self, record: dict[str, Any]) -> None:
        seq = record["seq"]
        if record.get("kind") == "open":
            self.sessions += 1
            self.expected, self.handing_over = 1, False
            return
        if self.sessions == 0:
            self.sessions = 1  # a file that starts mid-session (its head was rotated away)
        if self.expected is not None and seq > self.expected:
            self.gaps.append(
                {"session": self.sessions, "missing_from": self.expected, "missing_to": seq - 1}
            )
        elif self.expected is not None and seq < self.expected:
            self.backwards.append(
                {"session": self.sessions, "seq": seq, "after": self.expected - 1}
            )
        self.expected = seq + 1
        kind = record.get("kind", "decision")
        if kind != "decision":  # a note (e.g. an unproved guard run by choice)
            self.notes[str(kind)] += 1
            return
        self.decisions += 1
        self.by_state[str(record.get("state"))] += 1
        self.by_level[str(record.get("level"))] += 1
        self.by_band[str(record.get("band"))] += 1
        self.by_reason[str(record.get("reason"))] += 1
        self.interventions += bool(record.get("intervened"))
        self.faults += bool(record.get("fault"))
        if record.get("escalated"):
            self.escalations.append(_moment(record))
        edit = record.get("edit")
        handover = bool(edit.get("handover")) if isinstance(edit, dict) else False
        if handover and not self.handing_over:
            self.handovers.append(_moment(record))
        self.handing_over = handover
        stamp = record.get("wall_time")
        if isinstance(stamp, (int, float)):
            self.first_time = stamp if self.first_time is None else self.first_time
            self.last_time = stamp

    def result(self) -> dict[str, Any]:
        reasons = self.by_reason.most_common(TOP_REASONS)
        other = sum(self.by_reason.values()) - sum(n for _, n in reasons)
        return {
            "files": self.files,
            "sessions": self.sessions,
            "decisions": self.decisions,
            "interventions": self.interventions,
            "faults": self.faults,
            "by_state": dict(self.by_state.most_common()),
            "by_level": dict(sorted(self.by_level.items())),
            "by_band": dict(self.by_band.most_common()),
            "by_reason": dict(reasons) | ({"(other reasons)": other} if other else {}),
            "escalations": {
                "count": len(self.escalations),
                "first": self.escalations[0] if self.escalations else None,
                "last": self.escalations[-1] if self.escalations else None,
            },
            "handovers": {"count": len(self.handovers), "first": self.handovers[:5]},
            "gaps": self.gaps,
            "backwards": self.backwards,
            "torn_lines": self.torn,
            "notes": dict(self.notes),
            "first_wall_time": self.first_time,
            "last_wall_time": self.last_time,
        }


def summarize_audit(paths: Sequence[str | os.PathLike[str]]) -> dict[str, Any]:
    """The summary of the audit files ``paths`` (read in that order) as plain JSON data."""
    summary = _Summary()
    summary.files = [Path(p).name for p in paths]
    pending: dict[str, Any] | None = None  # an unreadable line: torn if its session ends there
    for path, number, record, last in read_audit(paths):
        if pending is not None and (record is None or record.get("kind") != "open"):
            summary.torn.append(pending | {"final": False})
            pending = None
        if record is None:
            pending = {"file": path.name, "line": number}
            if last:
                summary.torn.append(pending | {"final": True})
                pending = None
        else:
            if pending is not None:  # followed by a new session's header: torn by a crash
                summary.torn.append(pending | {"final": True})
                pending = None
            summary.add(record)
    return summary.result()


def render_summary(summary: dict[str, Any]) -> str:
    """The summary as text for a terminal.

    >>> print(render_summary(summarize_audit([])).splitlines()[0])
    audit log: 0 decisions in 0 session(s), 0 interventions, 0 faults
    """
    s = summary
    out = [
        f"audit log: {s['decisions']} decisions in {s['sessions']} session(s), "
        f"{s['interventions']} interventions, {s['faults']} faults"
    ]
    for title, key in (("state", "by_state"), ("level", "by_level"), ("band", "by_band")):
        out.append(f"by {title}: " + ", ".join(f"{k} {v}" for k, v in s[key].items()))
    out.append("by reason:")
    out += [f"  {n:>8}  {reason}" for reason, n in s["by_reason"].items()]
    esc = s["escalations"]
    out.append(f"escalations: {esc['count']}")
    for which in ("first", "last"):
        if esc[which]:
            m = esc[which]
            out.append(f"  {which}: seq {m['seq']}, step {m['step']}, {m['state']} ({m['band']})")
    out.append(f"hand-over requests: {s['handovers']['count']}")
    out += [f"  seq {m['seq']}, step {m['step']}" for m in s["handovers"]["first"]]
    gaps = s["gaps"]
    out.append(f"sequence gaps: {len(gaps)}" + (" (records lost)" if gaps else ""))
    out += [
        f"  session {g['session']}: seq {g['missing_from']}..{g['missing_to']} missing"
        for g in gaps[:20]
    ]
    if s["backwards"]:
        out.append(f"sequence going back without an open header: {len(s['backwards'])}")
    for kind, count in s.get("notes", {}).items():
        out.append(
            f"notes {kind}: {count}" + (" (a guard ran unproved)" if kind == "unproved" else "")
        )
    torn = s["torn_lines"]
    out.append(f"unreadable lines: {len(torn)}")
    out += [
        f"  {t['file']}:{t['line']}" + (" (last line: torn by a crash)" if t["final"] else "")
        for t in torn[:20]
    ]
    return "\n".join(out)
