"""The terminal form of an audit-log summary (:func:`~.logsummary.summarize_audit`): the text
``deepguard log summarize`` prints, every value from the file escaped for the terminal.

A *session* is one opening of the log (an ``open`` header); a *run* starts at an enforcer
reset — a bridge's new simulator connection, a campaign's new cell —, seen in the file where
the step counter restarts. Escalations and hand-overs are placed by run, step, time since the
first record, and sequence number, so the first and last ones are told apart even when both
happen at step 0 of their runs.

>>> print(_place({"run": 3, "step": 0, "seq": 41, "wall_time": 112.5}, 100.0))
run 3, step 0 (+12.5 s), seq 41
"""

from __future__ import annotations

import math
import re
from typing import Any

_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f\u200b-\u200f\u2028-\u202e\u2066-\u2069]")


def printable(text: object) -> str:
    """``text`` with control characters (ESC, OSC, CR, bidi overrides, …) escaped for a terminal.

    >>> print(printable("L3\\x1b]0;pwned\\x07"))
    L3\\x1b]0;pwned\\x07
    """
    return _CONTROL.sub(lambda m: ascii(m.group())[1:-1], str(text))


def _escaped(value: Any) -> Any:
    if isinstance(value, str):
        return printable(value)
    if isinstance(value, dict):
        return {printable(k): _escaped(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_escaped(v) for v in value]
    return value


def _plural(n: object, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def _place(moment: dict[str, Any], start: object) -> str:
    """Where a moment lies: ``run 3, step 0 (+12.5 s), seq 41`` (run and time when known)."""
    run = f"run {moment['run']}, " if moment.get("run") else ""
    stamp, at = moment.get("wall_time"), ""
    if all(isinstance(v, (int, float)) and math.isfinite(v) for v in (stamp, start)):
        at = f" (+{stamp - start:.1f} s)"  # type: ignore[operator]
    return f"{run}step {moment['step']}{at}, seq {moment['seq']}"


def render_summary(summary: dict[str, Any]) -> str:
    """The summary as text for a terminal (control characters from the file escaped).

    >>> from deepguard.enforcer.logsummary import summarize_audit
    >>> print(render_summary(summarize_audit([])).splitlines()[0])
    audit log: 0 decisions in 0 session(s) and 0 runs, 0 interventions, 0 faults
    """
    s = _escaped(summary)
    out = [
        f"audit log: {s['decisions']} decisions in {s['sessions']} session(s) and "
        f"{_plural(s.get('runs', 0), 'run')}, {s['interventions']} interventions, "
        f"{s['faults']} faults",
        "  (a session: one opening of the log; a run: from an enforcer reset, e.g. a new "
        "simulator connection, as the step counter restarts)",
    ]
    for title, key in (("state", "by_state"), ("level", "by_level"), ("band", "by_band")):
        out.append(f"by {title}: " + ", ".join(f"{k} {v}" for k, v in s[key].items()))
    out.append("by reason:")
    out += [f"  {n:>8}  {reason}" for reason, n in s["by_reason"].items()]
    esc = s["escalations"]
    out.append(f"escalations: {esc['count']}")
    start = s.get("first_wall_time")
    for which in ("first", "last"):
        if esc[which]:
            m = esc[which]
            out.append(f"  {which}: {_place(m, start)}, {m['state']} ({m['band']})")
    out.append(f"hand-over requests: {s['handovers']['count']}")
    out += [f"  {_place(m, start)}" for m in s["handovers"]["first"]]
    gaps = s["gaps"]
    count = s.get("gap_count", len(gaps))
    out.append(f"sequence gaps: {count}" + (" (records lost)" if count else ""))
    out += [
        f"  session {g['session']}: seq {g['missing_from']}..{g['missing_to']} missing"
        for g in gaps[:20]
    ]
    if s["backwards"]:
        back = s.get("backwards_count", len(s["backwards"]))
        out.append(f"sequence going back without an open header: {back}")
    for kind, n in s.get("notes", {}).items():
        out.append(f"notes {kind}: {n}" + (" (a guard ran unproved)" if kind == "unproved" else ""))
    torn = s["torn_lines"]
    out.append(f"unreadable lines: {s.get('unreadable_lines', len(torn))}")
    out += [
        f"  {t['file']}:{t['line']}" + (" (last line: torn by a crash)" if t["final"] else "")
        for t in torn[:20]
    ]
    return "\n".join(out)
