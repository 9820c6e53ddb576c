"""The runtime enforcer: steps the compiled automaton and edits O into O′.

The step is a table lookup: every signal's verdict is abstracted to its band by a monotone map,
the speed to its zone, and with the human event they make one mixed-radix symbol index; the
flat table gives the next state and the edit. No graph is walked, nothing heavy is imported.

>>> from deepguard.enforcer import Enforcer, compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> enforcer = Enforcer(compile_spec(load_spec(shipped_spec_path())))
>>> enforcer.step(0.01, (0.1, 0.7, 0.0), speed=8.0).command
Command(steer=0.1, throttle=0.7, brake=0.0)
>>> d = enforcer.step(0.08, (0.1, 0.7, 0.0), speed=8.0)
>>> d.state, d.band, d.command
('L3', 'novelty=B3', Command(steer=0.1, throttle=0.0, brake=0.8))

A multi-signal guard takes a mapping signal name -> verdict; a one-signal guard also takes the
verdict alone.

>>> from pathlib import Path
>>> two = Enforcer(compile_spec(load_spec(Path("examples/specs/v2-two-signals.yaml"))))
>>> d = two.step({"novelty": 0.06, "uncertainty": 0.4}, (0.1, 0.7, 0.0), 8.0)
>>> d.state, d.band, d.command
('agree.r0', 'novelty=B2 uncertainty=B2', Command(steer=0.1, throttle=0.0, brake=0.3))

**Bad input never raises.** Whatever the verdicts, command, speed or human event, ``step``
returns a :class:`Decision`; an input it cannot use is a *fault*: the decision has
``fault=True``, its ``reason`` names what was wrong (bounded to :data:`MAX_NOTE_CHARS`), and it
is recorded in the audit log.

================================  ==============================================================
input                             what the step does
================================  ==============================================================
a signal's verdict: NaN / ±inf,   a fault *of that signal*: the machine reads the signal's
out-of-range index, unknown band  ``fault_band`` (default its top band) and ``fault_level``
name, ``None``, an array, an      applies (``bool`` is not an index; scalars are
object, ``Verdict.fault``,        ``numbers.Real``: an ``ndarray`` such as ``np.array(0.06)``
missing from the mapping          is refused)
an unknown signal name; a         a fault of the *whole step*: every signal is read as the
command that is not three real    more restrictive of its band and its fault band; a bad
numbers (bools and strings are    command becomes :data:`FAIL_SAFE_COMMAND` (steer 0, throttle
not numbers, huge ints overflow)  0, brake 1) before the edit
speed: not a real number, NaN,    a whole-step fault, the vehicle counts as *moving* (no
±inf, negative                    hand-over is asked on an unknown speed)
human event: not one of           a whole-step fault, the event is ignored (read as ``"none"``)
``none``/``takeover``/``reengage``
the audit sink fails              the decision is returned unchanged; the failure is counted in
                                  ``audit.sink_failures`` and passed to ``on_sink_error``
================================  ==============================================================

A valid command that is out of range (throttle 5) is not a fault: edits only restrict, so O′
never has more throttle or less brake than O and the identity passes O bit for bit.
"""

from __future__ import annotations

import math
import warnings
from bisect import bisect_left, bisect_right
from collections.abc import Mapping, Sequence
from typing import Any, Literal

from deepguard.specs import ResolvedBands
from deepguard.specs.errors import DeepGuardWarning

from .audit import AuditLog
from .automaton import Automaton
from .decision import Decision, band_labels
from .edits import Command
from .errors import EnforcerError
from .readers import (
    FAIL_SAFE_COMMAND,
    MAX_NOTE_CHARS,
    MISSING,
    NO_CUTS_NOTE,
    describe_value,
    join_notes,
    read_command,
    read_speed_zone,
    read_verdict,
)
from .tables import signal_bands, step_cells

__all__ = [
    "FAIL_SAFE_COMMAND",
    "MAX_NOTE_CHARS",
    "Decision",
    "Enforcer",
    "band_labels",
    "signal_bands",
]

_HUMAN = {"none": 0, "takeover": 1, "reengage": 2}
_FAST_SEQUENCES = frozenset({tuple, list, Command})  # read in the step itself
_INF = math.inf
_new = tuple.__new__  # builds NamedTuples from a tuple without argument parsing


class Enforcer:
    """Runs a compiled guard in a control loop.

    ``step(verdicts, command, speed, human)`` takes every signal's verdict (a mapping signal
    name -> verdict; a one-signal guard also takes the verdict alone): a
    :class:`~deepguard.specs.Verdict`, a band name (``"B2"``), a band index (``int``) or a raw
    score (``float``; needs resolved cut points), the ADS command (steer, throttle, brake) and
    the speed (m/s, ≥ 0), and returns a :class:`Decision` whose ``command`` is O′. It never
    raises: bad input is a fault (see the module's table) recorded in :attr:`audit`.
    ``audit_errors`` counts exceptions raised by a custom ``audit`` object (an
    :class:`AuditLog` never raises).

    ``backend="c"`` steps the generated C enforcer instead of the Python table
    (:mod:`deepguard.enforcer.native`: compiled once per automaton with the system C compiler;
    :class:`EnforcerError` if it cannot be built): the same decisions, faults, notes and audit
    records, at a fraction of the cost per step.
    """

    def __init__(
        self,
        automaton: Automaton,
        bands: Mapping[str, ResolvedBands] | ResolvedBands | None = None,
        audit: AuditLog | None = None,
        *,
        backend: Literal["python", "c"] = "python",
    ) -> None:
        if backend not in ("python", "c"):
            raise EnforcerError(f"unknown enforcer backend {backend!r}; choose 'python' or 'c'")
        table = automaton.table
        spec = automaton.spec
        self.automaton = automaton
        self._native: Any = None
        self._audit = audit if audit is not None else AuditLog()
        self._audit_errors = 0
        self._warned_no_cuts: set[str] = set()
        self._names = tuple(s.name for s in automaton.states)
        self._levels = tuple(s.level for s in automaton.states)
        self._modes = tuple(s.mode for s in automaton.states)
        self._signals = spec.signal_names
        self._signal_cuts = signal_bands(automaton, bands)
        self._signal_zones = automaton.signal_zones
        self._fault_zones = tuple(s.fault_zone for s in spec.signals.values())
        self._radix = tuple(len(z) + 1 for z in self._signal_zones)
        self._speed_cuts = automaton.speed_cuts
        self._n_speeds = len(self._speed_cuts) + 1
        self._fast = tuple(zip(self._signals, self._signal_cuts, self._radix))
        self._single = len(self._signals) == 1
        self._single_cuts = self._signal_cuts[0] if self._single else None
        self._labels = band_labels(self._signals, self._signal_zones)
        self._cells = step_cells(automaton, table)
        self._initial = automaton.state_index(automaton.initial)
        self._state = self._initial
        self._step = 0
        if backend == "c":
            from .native import native_stepper

            self._native = native_stepper(self, bands)
            self.step = self._native.step  # type: ignore[method-assign]  # no Python frame

    @property
    def backend(self) -> str:
        """``"python"`` or ``"c"`` (the generated C enforcer steps)."""
        return "python" if self._native is None else "c"

    @property
    def audit(self) -> AuditLog:
        """The audit log every intervention, fault and state change is appended to."""
        return self._audit

    @audit.setter
    def audit(self, audit: AuditLog) -> None:
        self._audit = audit
        if self._native is not None:
            append = getattr(audit, "append", None)
            self._native.set_audit(append if callable(append) else None)

    @property
    def audit_errors(self) -> int:
        """Exceptions raised by a custom ``audit`` object (counted, never raised)."""
        return self._native.audit_errors if self._native is not None else self._audit_errors

    @property
    def bands(self) -> dict[str, ResolvedBands]:
        """The resolved cut points of every signal that has them."""
        return {
            name: ResolvedBands(cuts=cuts, zones=zones)
            for name, cuts, zones in zip(self._signals, self._signal_cuts, self._signal_zones)
            if cuts is not None
        }

    @property
    def _current(self) -> int:
        return self._native.state if self._native is not None else self._state

    @property
    def state(self) -> str:
        """Name of the current state."""
        return self._names[self._current]

    @property
    def level(self) -> int:
        """Guard level in force (0 = none)."""
        return self._levels[self._current]

    @property
    def mode(self) -> str:
        """``auto``, ``disengaged`` or ``manual``."""
        return self._modes[self._current]

    def reset(self) -> None:
        """Back to NOMINAL, step counter at 0 (the audit log is kept)."""
        self._state = self._initial
        self._step = 0
        if self._native is not None:
            self._native.reset()

    def _read(self, verdicts: Any) -> tuple[list[int], list[bool], str, bool]:
        """(bands, faulted, note, whole-step fault) of every signal; never raises: a mapping
        whose ``get``, iteration or keys misbehave (a sensor bus that times out) faults every
        signal."""
        try:
            return self._read_mapping(verdicts)
        except Exception as exc:  # noqa: BLE001 - anything unusable is a fault, never an exception
            n = len(self._signals)
            kind = type(exc).__name__
            return (
                [0] * n,
                [True] * n,
                f"unreadable signals {describe_value(verdicts)} ({kind})",
                True,
            )

    def _read_mapping(self, verdicts: Any) -> tuple[list[int], list[bool], str, bool]:
        signals = self._signals
        if not isinstance(verdicts, Mapping):
            if not self._single:
                note = (
                    f"expected a mapping of {len(signals)} signals, got {describe_value(verdicts)}"
                )
                return [0] * len(signals), [True] * len(signals), note, True
            verdicts = {signals[0]: verdicts}
        bands, faulted, note = [], [], ""
        for i, name in enumerate(signals):
            band, why = read_verdict(
                verdicts.get(name, MISSING), self._signal_zones[i], self._signal_cuts[i]
            )
            bands.append(band)
            faulted.append(bool(why))
            if why:
                note = join_notes(note, f"{name}: {why}")
                if why is NO_CUTS_NOTE and name not in self._warned_no_cuts:
                    self._warn_no_cuts(name)
        unknown = [k for k in verdicts if not (type(k) is str and k in signals)]
        if unknown:
            return (
                bands,
                faulted,
                join_notes(note, f"unknown signal(s) {describe_value(unknown)}"),
                True,
            )
        return bands, faulted, note, False

    def _warn_no_cuts(self, name: str) -> None:
        """Once per signal: raw scores of a signal without cut points all fault (a ``scale:
        far`` spec stepped without ``bands=``), so the car stops from the first step."""
        self._warned_no_cuts.add(name)
        warnings.warn(
            f"Enforcer of {self.automaton.spec.name!r}: signal {name!r} is given raw scores "
            "but has no cut points (its cuts are false-alarm rates), so every step faults "
            "and the fail-safe applies: pass bands=, e.g. "
            "deepguard.monitors.calibrate_guard(spec, nominal_scores).bands",
            DeepGuardWarning,
            stacklevel=7,  # the caller of step (through the readers, Python or C backend)
        )

    def _values(self, verdicts: Any, whole_step_fault: bool) -> tuple[int, str, bool]:
        """(mixed-radix index of the signal values, note, whole-step fault)."""
        bands, faulted, note, everything = self._read(verdicts)
        everything = everything or whole_step_fault
        index = 0
        for i, base in enumerate(self._radix):
            # a whole-step fault reads each signal as the more restrictive of band and fault band
            if faulted[i] or (everything and bands[i] <= self._fault_zones[i]):
                index = index * base + base - 1
            else:
                index = index * base + bands[i]
        return index, note, everything

    def _fast_values(self, verdicts: Any) -> int | None:
        """The index for well-formed raw scores (the hot path), else ``None``."""
        if type(verdicts) is float:
            cuts = self._single_cuts
            if cuts is not None and verdicts - verdicts == 0.0:
                return bisect_right(cuts, verdicts)
            return None
        if type(verdicts) is dict and len(verdicts) == len(self._signals):
            index = 0
            try:
                for name, cuts, base in self._fast:
                    value = verdicts.get(name)  # a key whose __eq__ raises: the slow path
                    if type(value) is not float or cuts is None or value - value != 0.0:
                        return None
                    index = index * base + bisect_right(cuts, value)
            except Exception:  # noqa: BLE001 - read again, never raising, by _read
                return None
            return index
        return None

    def step(
        self,
        verdicts: Mapping[str, Any] | Any,
        command: Sequence[float],
        speed: float,
        human: str = "none",
    ) -> Decision:
        """One control step over every signal: the :class:`Decision` with O′; never raises."""
        return self._apply(*self._read_step(verdicts, command, speed, human))

    def _read_step(
        self, verdicts: Any, command: Any, speed: Any, human: Any
    ) -> tuple[int, int, int, tuple[float, float, float], str]:
        """A step's inputs as the table reads them: the signal values' mixed-radix index, the
        speed zone, the human code, the command and the fault note (empty: none)."""
        note, everything = "", False
        valid = False
        if type(command) in _FAST_SEQUENCES and len(command) == 3:
            steer, throttle, brake = command
            if (
                isinstance(steer, float)
                and isinstance(throttle, float)
                and isinstance(brake, float)
            ):
                try:  # numpy float64 included
                    steer, throttle, brake = float(steer), float(throttle), float(brake)
                    valid = not ((steer - steer) or (throttle - throttle) or (brake - brake))
                except Exception:  # noqa: BLE001 - a float subclass whose __float__ raises
                    pass
        if not valid:
            steer, throttle, brake, more = read_command(command)
            if more:
                note, everything = more, True
        if type(speed) is float and 0.0 <= speed < _INF:
            zone = bisect_left(self._speed_cuts, speed)
        else:
            zone, more = read_speed_zone(speed, self._speed_cuts)
            if more:
                note, everything = join_notes(note, more), True
        h = _HUMAN.get(human) if type(human) is str else None
        if h is None:
            note, everything = (
                join_notes(note, f"unknown human event {describe_value(human)}"),
                True,
            )
            h = 0
        values = None if everything else self._fast_values(verdicts)
        if values is None:
            values, signal_note, everything = self._values(verdicts, everything)
            note = join_notes(signal_note, note) if note else signal_note
        return values, zone, h, (steer, throttle, brake), note

    def _apply(
        self, values: int, zone: int, human: int, command: tuple[float, float, float], note: str
    ) -> Decision:
        previous = self._state
        sym = (values * self._n_speeds + zone) * 3 + human
        state, edit, intervened, reason, name, level, mode, cap, floor = self._cells[previous][sym]
        self._state = state
        steer, throttle, brake = command
        out = _new(
            Command,
            (steer, throttle if throttle <= cap else cap, brake if brake >= floor else floor),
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
                self._labels[values],
                bool(note),
                out,
                edit,
                intervened,
                reason,
            ),
        )
        self._step += 1
        if intervened or note or state != previous:
            try:
                self._audit.append(decision, escalated=level > self._levels[previous])
            except Exception:  # noqa: BLE001 - a custom audit object; AuditLog never raises
                self._audit_errors += 1
        return decision
