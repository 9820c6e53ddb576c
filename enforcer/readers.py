"""Reading the runtime's inputs without ever raising: verdicts, commands, speeds.

Each reader returns what it could read and a *note*; a non-empty note means the input was
unusable and the enforcer treats it as a fault (the spec's fail-safe, recorded in the audit
log). Notes are bounded (:data:`MAX_NOTE_CHARS`) and built from bounded ``repr`` s.

>>> read_command((0.1, float("nan"), 0.0))[:3]
(0.0, 0.0, 1.0)
>>> read_verdict("B2", ("N", "B1", "B2"), None)
(2, '')
"""

from __future__ import annotations

import numbers
import reprlib
from bisect import bisect_left, bisect_right
from collections.abc import Mapping, Set
from itertools import islice
from typing import Any

from deepguard.specs import Verdict

from .edits import Command

#: O′ for a command the enforcer cannot read (before the fail-safe edit, which keeps it).
FAIL_SAFE_COMMAND = Command(0.0, 0.0, 1.0)

#: Longest fault note appended to a decision's reason (the audit log bounds reasons again).
MAX_NOTE_CHARS = 240

#: The fault note of a raw score for a signal without cut points (a ``scale: far`` signal
#: stepped without ``bands=``).
NO_CUTS_NOTE = (
    "a score was given but the signal has no resolved cut points (scale: far: pass the "
    "Enforcer bands=, e.g. deepguard.monitors.calibrate_guard(spec, nominal).bands)"
)

#: A signal's entry absent from the mapping a step was given.
MISSING = object()

_NOT_SEQUENCES = (str, bytes, bytearray, Set, Mapping)  # iterable, but not a command
_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = 48
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 4


def describe_value(value: object) -> str:
    """A short, bounded ``repr`` that never raises (for fault notes).

    >>> describe_value(list(range(200_000)))
    '[0, 1, 2, 3, ...]'
    >>> describe_value("x" * 1000)[:12]
    "'xxxxxxxxxxx"
    """
    try:
        text = _REPR.repr(value)
    except Exception:  # noqa: BLE001 - a __repr__ that raises
        text = f"<{type(value).__name__} object>"
    return text if len(text) <= 80 else text[:77] + "..."


def join_notes(note: str, more: str) -> str:
    """Two fault notes as one (``"a; b"``)."""
    return f"{note}; {more}" if note else more


def _real(value: object) -> float:
    """``value`` as a finite float; raises ``ValueError``/``TypeError``/... when it is not one."""
    if type(value) is not float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise TypeError(f"{type(value).__name__} is not a real number")
        value = float(value)  # may raise (OverflowError for a huge int, a failing __float__)
    if value - value != 0.0:  # NaN or inf
        raise ValueError("not finite")
    return value  # type: ignore[return-value]


def read_command(command: object) -> tuple[float, float, float, str]:
    """(steer, throttle, brake, note): the command as finite floats, or the fail-safe and why.

    A command is a sequence of exactly three real numbers (tuple, list, :class:`Command`, a
    numpy array of shape (3,)); not a string, set or mapping, and ``bool`` and ``str`` items are
    not numbers.

    >>> read_command((0.1, 0.5, 0))
    (0.1, 0.5, 0.0, '')
    """
    try:
        items = tuple(islice(iter(command), 4))  # type: ignore[call-overload]
        if isinstance(command, _NOT_SEQUENCES) or len(items) != 3:
            raise ValueError("not three items")
        steer, throttle, brake = (_real(x) for x in items)
    except Exception as exc:  # noqa: BLE001 - anything unusable is a fault, never an exception
        kind = "non-finite" if isinstance(exc, ValueError) and str(exc) == "not finite" else ""
        note = f"{kind or 'malformed'} command {describe_value(command)}"
        return FAIL_SAFE_COMMAND + (note,)
    return steer, throttle, brake, ""


def read_speed_zone(speed: object, cuts: tuple[float, ...]) -> tuple[int, str]:
    """(speed zone, note): zone 0 is ``speed <= cuts[0]`` (stopped). An unusable speed (not a
    real number, NaN, inf, negative) is the fastest zone: no hand-over is asked on it.

    >>> read_speed_zone(0.05, (0.1,)), read_speed_zone(-1.0, (0.1,))[0]
    ((0, ''), 1)
    """
    try:
        value = _real(speed)
    except Exception:  # noqa: BLE001
        return len(cuts), f"unusable speed {describe_value(speed)} (counted as moving)"
    if value < 0.0:
        return len(cuts), f"negative speed {value!r} (speed is a magnitude; counted as moving)"
    return bisect_left(cuts, value), ""


def _verdict_like(verdict: Any) -> bool:
    return isinstance(verdict, Verdict) or (
        getattr(verdict, "zone", None) is not None and not isinstance(verdict, str | numbers.Number)
    )


def read_verdict(
    verdict: Any, zones: tuple[str, ...], cuts: tuple[float, ...] | None
) -> tuple[int, str]:
    """(band, note) of one signal's verdict: a :class:`~deepguard.specs.Verdict` (or any object
    with ``zone``/``fault``), a band name, a band index (``int``) or, with ``cuts``, a raw score.

    >>> read_verdict(0.07, ("N", "B1"), (0.05,)), read_verdict(7, ("N", "B1"), None)[1]
    ((1, ''), 'band index 7 out of range')
    """
    try:
        if verdict is MISSING:
            return 0, "missing"
        if _verdict_like(verdict):
            if getattr(verdict, "fault", False):
                reason = str(getattr(verdict, "reason", ""))[:MAX_NOTE_CHARS]
                return 0, reason or "monitor fault"
            verdict = verdict.zone
            if isinstance(verdict, numbers.Real) and not isinstance(verdict, numbers.Integral):
                kind = type(verdict).__name__
                return 0, f"band index {describe_value(verdict)} (a {kind}) is not an integer"
        if isinstance(verdict, str):
            if verdict in zones:
                return zones.index(verdict), ""
            return 0, f"unknown band {describe_value(verdict)}"
        if isinstance(verdict, bool):
            return 0, f"a bool ({verdict}) is not a verdict"
        if verdict is None:
            return 0, "no verdict"
        if isinstance(verdict, numbers.Integral):  # numpy integers included
            index = int(verdict)
            if 0 <= index < len(zones):
                return index, ""
            return 0, f"band index {describe_value(index)} out of range"
        if isinstance(verdict, numbers.Real):  # numpy floats included
            if cuts is None:
                return 0, NO_CUTS_NOTE
            score = float(verdict)
            if score - score != 0.0:
                return 0, f"non-finite score {score}"
            return bisect_right(cuts, score), ""
    except Exception as exc:  # noqa: BLE001 - a verdict whose fields misbehave
        return 0, f"unusable verdict {describe_value(verdict)} ({type(exc).__name__})"
    return 0, f"unusable verdict of type {type(verdict).__name__}: {describe_value(verdict)}"
