"""The runtime enforcer: steps the compiled automaton and edits O into O′.

The step is a table lookup: the verdict is abstracted to its band by a monotone map, combined
with the vehicle's stopped flag, the human event and the fault flag into one symbol index, and
the flat table gives the next state and the edit. No graph is walked, nothing heavy is imported.

>>> from deepguard.enforcer import Enforcer, compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> spec = load_spec(shipped_spec_path())
>>> enforcer = Enforcer(compile_spec(spec), bands=spec.bands.resolve())
>>> enforcer.step(0.01, (0.1, 0.7, 0.0), speed=8.0).command
Command(steer=0.1, throttle=0.7, brake=0.0)
>>> d = enforcer.step(0.08, (0.1, 0.7, 0.0), speed=8.0)
>>> d.state, d.command
('L3', Command(steer=0.1, throttle=0.0, brake=0.8))

**Bad input never raises.** Whatever the verdict, command, speed or human event, ``step``
returns a :class:`Decision`; an input it cannot use is a *fault*: the machine reads the spec's
fail-safe band (``timing.fault_band``), the decision has ``fault=True``, its ``reason`` names
what was wrong (bounded to :data:`MAX_NOTE_CHARS`), and it is recorded in the audit log.

================================  ==============================================================
input                             what the step does
================================  ==============================================================
verdict: NaN / ±inf score         fault
verdict: zone index out of range  fault (``bool`` is not an index)
verdict: unknown band name        fault
verdict: ``None``, an array,      fault (scalars are ``numbers.Real``: Python and numpy scalars;
other objects                     an ``ndarray`` such as ``np.array(0.06)`` is refused)
verdict: ``Verdict.fault``        fault, the monitor's reason
command: not three real numbers   fault; O′ = :data:`FAIL_SAFE_COMMAND` (steer 0, throttle 0,
or any non-finite item            brake 1), then the fail-safe edit; bools and strings are not
                                  numbers, huge ints overflow and are refused
speed: not a real number          fault, the vehicle counts as *moving* (no hand-over is asked
(``None``, str), NaN, ±inf,       on an unknown speed; the fail-safe band brakes it to a stop)
negative
human event: not one of           fault, the event is ignored (read as ``"none"``)
``none``/``takeover``/``reengage``
the audit sink fails              the decision is returned unchanged; the failure is counted in
                                  ``audit.sink_failures`` and passed to ``on_sink_error``
================================  ==============================================================

A valid command that is out of range (throttle 5) is not a fault: edits only restrict, so O′
never has more throttle or less brake than O and the identity passes O bit for bit.
"""

from __future__ import annotations

import math
import numbers
import reprlib
from bisect import bisect_right
from collections.abc import Mapping, Sequence, Set
from itertools import islice
from typing import Any, NamedTuple

from deepguard.specs import ResolvedBands, Verdict

from .audit import AuditLog
from .automaton import Automaton
from .edits import Command, Edit
from .errors import EnforcerError

_HUMAN = {"none": 0, "takeover": 1, "reengage": 2}
_NOT_SEQUENCES = (str, bytes, bytearray, Set, Mapping)  # iterable, but not a command
_FAST_SEQUENCES = frozenset({tuple, list, Command})  # read in the step itself
_INF = math.inf

#: O′ for a command the enforcer cannot read (before the fail-safe band's edit, which keeps it).
FAIL_SAFE_COMMAND = Command(0.0, 0.0, 1.0)

#: Longest fault note appended to a decision's reason (the audit log bounds reasons again).
MAX_NOTE_CHARS = 240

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


def _join(note: str, more: str) -> str:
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

    Never raises. A command is a sequence of exactly three real numbers (tuple, list,
    :class:`Command`, a numpy array of shape (3,)); not a string, set or mapping, and ``bool``
    and ``str`` items are not numbers.

    >>> read_command((0.1, 0.5, 0))
    (0.1, 0.5, 0.0, '')
    >>> read_command((0.1, float("nan"), 0.0))[:3]
    (0.0, 0.0, 1.0)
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


def read_speed(speed: object, stop_speed: float) -> tuple[bool, str]:
    """(stopped, note): whether the vehicle counts as stopped, and a fault note if unusable.

    Never raises. An unusable speed (not a real number, NaN, inf, negative) counts as *moving*.

    >>> read_speed(0.05, 0.1), read_speed(-1.0, 0.1)[0], read_speed(None, 0.1)[0]
    ((True, ''), False, False)
    """
    try:
        value = _real(speed)
    except Exception:  # noqa: BLE001
        return False, f"unusable speed {describe_value(speed)} (counted as moving)"
    if value < 0.0:
        return False, f"negative speed {value!r} (speed is a magnitude; counted as moving)"
    return value <= stop_speed, ""


class Decision(NamedTuple):
    """What the enforcer decided in one step."""

    step: int
    state: str
    level: int
    mode: str
    band: str
    fault: bool
    command: Command
    edit: Edit
    intervened: bool
    reason: str

    @property
    def warning(self) -> bool:
        """Lane-departure warning raised."""
        return self.edit.warning

    @property
    def handover(self) -> bool:
        """Hand-over to the human requested."""
        return self.edit.handover

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form."""
        record = self._asdict()
        record["command"] = list(self.command)
        record["edit"] = self.edit._asdict()
        return record


_new = tuple.__new__  # builds NamedTuples from a tuple without argument parsing


class Enforcer:
    """Runs a compiled guard in a control loop.

    ``step(verdict, command, speed, human)`` takes the monitor's verdict (a
    :class:`~deepguard.specs.Verdict`, a band name (``"B2"``) or zone index (``int``), or a raw
    score (``float``; needs ``bands``)), the ADS command (steer, throttle, brake) and the speed
    (m/s, ≥ 0), and returns a :class:`Decision` whose ``command`` is O′. It never raises: bad
    input is a fault (the spec's fail-safe band, see the module's table) recorded in
    :attr:`audit`. ``audit_errors`` counts exceptions raised by a custom ``audit`` object (an
    :class:`AuditLog` never raises).
    """

    def __new__(cls, automaton: Automaton, *args: Any, **kwargs: Any) -> Enforcer:
        """A v2 automaton gets the multi-signal step (:mod:`deepguard.enforcer.runtime_v2`)."""
        if cls is Enforcer and getattr(automaton, "signals", ()):
            from .runtime_v2 import MultiSignalEnforcer

            return super().__new__(MultiSignalEnforcer)
        return super().__new__(cls)

    def __init__(
        self,
        automaton: Automaton,
        bands: ResolvedBands | None = None,
        audit: AuditLog | None = None,
    ) -> None:
        table = automaton.table
        if bands is not None and tuple(bands.zones) != automaton.zones:
            raise EnforcerError(
                f"bands {bands.zones} do not match the automaton's zones {automaton.zones}"
            )
        self.automaton = automaton
        self.bands = bands
        self.audit = audit if audit is not None else AuditLog()
        self.audit_errors = 0
        self._names = tuple(s.name for s in automaton.states)
        self._levels = tuple(s.level for s in automaton.states)
        self._modes = tuple(s.mode for s in automaton.states)
        self._zones = automaton.zones
        self._n_zones = len(automaton.zones)
        self._cuts = tuple(bands.cuts) if bands is not None else None
        # one cell per (state, symbol): next state, edit, intervened?, reason, the next state's
        # name/level/mode, and the throttle cap / brake floor to apply
        self._cells = tuple(
            tuple(
                (
                    nxt,
                    table.edits[out],
                    not table.edits[out].is_identity,
                    why,
                    automaton.states[nxt].name,
                    automaton.states[nxt].level,
                    automaton.states[nxt].mode,
                    # neutral bounds become infinite so that O passes exactly (even out of range)
                    table.edits[out].max_throttle
                    if table.edits[out].max_throttle < 1
                    else math.inf,
                    table.edits[out].min_brake if table.edits[out].min_brake > 0 else -math.inf,
                )
                for nxt, out, why in zip(nxt_row, out_row, why_row)
            )
            for nxt_row, out_row, why_row in zip(table.next_state, table.output, table.reasons)
        )
        self._stop_speed = getattr(automaton.spec.timing, "stop_speed", 0.0)  # v2: speed zones
        self._initial = automaton.state_index(automaton.initial)
        self._state = self._initial
        self._step = 0

    @property
    def state(self) -> str:
        """Name of the current state."""
        return self._names[self._state]

    @property
    def level(self) -> int:
        """Guard level in force (0 = none)."""
        return self._levels[self._state]

    @property
    def mode(self) -> str:
        """``auto``, ``disengaged`` or ``manual``."""
        return self._modes[self._state]

    def reset(self) -> None:
        """Back to NOMINAL, step counter at 0 (the audit log is kept)."""
        self._state = self._initial
        self._step = 0

    def _zone(self, verdict: Any) -> tuple[int, bool, str]:
        """Zone index, fault flag and a fault note for any verdict; never raises."""
        try:
            if isinstance(verdict, Verdict):
                if verdict.fault:
                    return 0, True, str(verdict.reason)[:MAX_NOTE_CHARS] or "monitor fault"
                return self._zone_of(verdict.zone, scores=False)
            if verdict is None:
                return 0, True, "no verdict"
            zone = getattr(verdict, "zone", None)
            if zone is not None and not isinstance(verdict, (str, numbers.Number)):
                # a verdict-like object from another monitor implementation
                if getattr(verdict, "fault", False):
                    reason = str(getattr(verdict, "reason", ""))[:MAX_NOTE_CHARS]
                    return 0, True, reason or "monitor fault"
                return self._zone_of(zone, scores=False)
            return self._zone_of(verdict, scores=True)
        except Exception as exc:  # noqa: BLE001 - a verdict whose fields misbehave
            return 0, True, f"unusable verdict {describe_value(verdict)} ({type(exc).__name__})"

    def _zone_of(self, value: Any, scores: bool) -> tuple[int, bool, str]:
        """A zone index (``int``), band name (``str``) or, with ``scores``, a score."""
        if isinstance(value, str):
            if value in self._zones:
                return self._zones.index(value), False, ""
            return 0, True, f"unknown band {describe_value(value)}"
        if isinstance(value, bool):
            return 0, True, f"a bool ({value}) is not a verdict"
        if isinstance(value, numbers.Integral):  # numpy integers included
            index = int(value)
            if 0 <= index < self._n_zones:
                return index, False, ""
            return 0, True, f"band index {describe_value(index)} out of range"
        if scores and isinstance(value, numbers.Real):  # numpy floats included
            if self._cuts is None:
                return 0, True, "a score was given but the enforcer has no band thresholds"
            score = float(value)
            if score - score != 0.0:
                return 0, True, f"non-finite score {score}"
            return bisect_right(self._cuts, score), False, ""
        return 0, True, f"unusable verdict of type {type(value).__name__}: {describe_value(value)}"

    def step(
        self,
        verdict: Verdict | float | int | str | None,
        command: Sequence[float],
        speed: float,
        human: str = "none",
    ) -> Decision:
        """One control step: returns the :class:`Decision` with O′ in ``.command``; never raises."""
        # fast paths for well-formed input; anything else goes through the never-raising readers
        if type(verdict) is float and self._cuts is not None and verdict - verdict == 0.0:
            zone, fault, note = bisect_right(self._cuts, verdict), False, ""
        else:
            zone, fault, note = self._zone(verdict)
        valid = False
        if type(command) in _FAST_SEQUENCES and len(command) == 3:
            steer, throttle, brake = command
            if (
                isinstance(steer, float)  # numpy float64 included
                and isinstance(throttle, float)
                and isinstance(brake, float)
            ):
                try:
                    steer, throttle, brake = float(steer), float(throttle), float(brake)
                    valid = not ((steer - steer) or (throttle - throttle) or (brake - brake))
                except Exception:  # noqa: BLE001 - a float subclass whose __float__ raises
                    pass
        if not valid:
            steer, throttle, brake, more = read_command(command)
            if more:
                fault, note = True, _join(note, more)
        if type(speed) is float and 0.0 <= speed < _INF:
            stopped = speed <= self._stop_speed
        else:
            stopped, more = read_speed(speed, self._stop_speed)
            if more:
                fault, note = True, _join(note, more)
        h = _HUMAN.get(human) if type(human) is str else None
        if h is None:
            fault, note, h = True, _join(note, f"unknown human event {describe_value(human)}"), 0
        previous = self._state
        sym = ((zone * 2 + stopped) * 3 + h) * 2 + fault
        state, edit, intervened, reason, name, level, mode, cap, floor = self._cells[previous][sym]
        self._state = state
        out = _new(
            Command,
            (
                steer,
                throttle if throttle <= cap else cap,
                brake if brake >= floor else floor,
            ),
        )
        if note:
            reason = f"{reason} [{note[:MAX_NOTE_CHARS]}]"
        decision = _new(
            Decision,
            (
                self._step,
                name,
                level,
                mode,
                self._zones[zone],
                fault,
                out,
                edit,
                intervened,
                reason,
            ),
        )
        self._step += 1
        if intervened or fault or state != previous:
            try:
                self.audit.append(decision, escalated=level > self._levels[previous])
            except Exception:  # noqa: BLE001 - a custom audit object; AuditLog never raises
                self.audit_errors += 1
        return decision
