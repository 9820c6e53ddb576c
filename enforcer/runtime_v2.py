"""The runtime enforcer of a v2 (multi-signal) guard: the same flat-table step as v1.

``step(verdicts, command, speed, human)`` takes a mapping signal name -> verdict (a
:class:`~deepguard.specs.Verdict`, a band name, a band index or a raw score); a one-signal spec
also takes a single verdict. Each signal is abstracted to its band, the speed to its zone
(``vehicle.stop_speed`` and the speed cuts), and the symbol index is one mixed-radix sum.

Bad input never raises, it is a fault (the spec's fail-safe, recorded in the audit log):

* a missing signal, or a value that is no verdict (NaN, unknown band, out of range, ...) is a
  fault *of that signal*;
* an unknown signal name, an unusable speed, command or human event is a fault of *every*
  signal (the input is not what the spec describes); an unusable speed counts as the fastest
  zone (no hand-over is asked on an unknown speed).

>>> from pathlib import Path
>>> from deepguard.enforcer import Enforcer, compile_spec
>>> from deepguard.specs import load_spec
>>> enforcer = Enforcer(compile_spec(load_spec(Path("examples/specs/v2-two-signals.yaml"))))
>>> enforcer.step({"novelty": 0.01, "uncertainty": 0.1}, (0.1, 0.7, 0.0), 8.0).command
Command(steer=0.1, throttle=0.7, brake=0.0)
>>> d = enforcer.step({"novelty": 0.06, "uncertainty": 0.4}, (0.1, 0.7, 0.0), 8.0)
>>> d.state, d.band, d.command
('agree.r0', 'novelty=B2 uncertainty=B2', Command(steer=0.1, throttle=0.0, brake=0.3))
>>> d = enforcer.step({"novelty": 0.01}, (0.1, 0.7, 0.0), 8.0)
>>> d.state, d.fault, d.reason.endswith("[uncertainty: missing]")
('stop', True, True)
"""

from __future__ import annotations

import math
import numbers
from bisect import bisect_left, bisect_right
from collections.abc import Mapping, Sequence
from typing import Any

from deepguard.specs import ResolvedBands, Verdict

from .audit import AuditLog
from .automaton import Automaton
from .edits import Command
from .runtime import (
    _FAST_SEQUENCES,
    _HUMAN,
    MAX_NOTE_CHARS,
    Decision,
    Enforcer,
    _join,
    _new,
    describe_value,
    read_command,
)

_MISSING = object()


class MultiSignalEnforcer(Enforcer):
    """:class:`~deepguard.enforcer.Enforcer` for a v2 automaton (``Enforcer(...)`` builds one
    for a v2 automaton). ``bands`` maps signal names to resolved cut points; signals on the
    ``error`` scale resolve themselves, ``far`` signals without bands take band names or
    indices only (a raw score is then a fault)."""

    def __init__(
        self,
        automaton: Automaton,
        bands: Mapping[str, ResolvedBands] | ResolvedBands | None = None,
        audit: AuditLog | None = None,
    ) -> None:
        super().__init__(automaton, None, audit)
        spec: Any = automaton.spec
        self._signals = tuple(spec.signals)
        if isinstance(bands, ResolvedBands):
            bands = {self._signals[0]: bands} if len(self._signals) == 1 else {}
        bands = dict(bands or {})
        self._signal_cuts = tuple(
            tuple(bands[n].cuts)
            if n in bands
            else tuple(s.resolve().cuts)
            if s.scale == "error"
            else None
            for n, s in spec.signals.items()
        )
        self._signal_zones = tuple(s.zones for s in spec.signals.values())
        self._radix = tuple(len(z) + 1 for z in self._signal_zones)
        self._speed_cuts = tuple(spec.speed_cuts)
        self._n_speeds = len(self._speed_cuts) + 1
        self._fast = tuple(zip(self._signals, self._signal_cuts, self._radix))
        # Decision.band per signal-values index: 'novelty=B2 uncertainty=N'
        labels = [""]
        for name, zones in zip(self._signals, self._signal_zones):
            values = [f"{name}={z}" for z in zones] + [f"{name}=fault"]
            labels = [f"{a} {v}".strip() for a in labels for v in values]
        self._labels = tuple(labels)

    def _value(self, i: int, verdict: Any) -> tuple[int, str]:
        """(band, note) for signal ``i``; a note means a fault. Never raises."""
        cuts = self._signal_cuts[i]
        if type(verdict) is float and cuts is not None and verdict - verdict == 0.0:
            return bisect_right(cuts, verdict), ""
        zones = self._signal_zones[i]
        try:
            if verdict is _MISSING:
                return 0, "missing"
            if isinstance(verdict, Verdict) or (
                getattr(verdict, "zone", None) is not None
                and not isinstance(verdict, str | numbers.Number)
            ):
                if getattr(verdict, "fault", False):
                    return 0, str(getattr(verdict, "reason", ""))[:MAX_NOTE_CHARS] or "fault"
                verdict = verdict.zone
                if isinstance(verdict, numbers.Real) and not isinstance(verdict, numbers.Integral):
                    return 0, f"band index {describe_value(verdict)} is not an integer"
            if isinstance(verdict, str):
                return (
                    (zones.index(verdict), "")
                    if verdict in zones
                    else (0, f"unknown band {describe_value(verdict)}")
                )
            if isinstance(verdict, bool) or verdict is None:
                return 0, f"unusable verdict {describe_value(verdict)}"
            if isinstance(verdict, numbers.Integral):
                index = int(verdict)
                return (
                    (index, "")
                    if 0 <= index < len(zones)
                    else (0, f"band index {describe_value(index)} out of range")
                )
            if isinstance(verdict, numbers.Real):
                score = float(verdict)
                if cuts is None:
                    return 0, "a score was given but the signal has no resolved cut points"
                if score - score != 0.0:
                    return 0, f"non-finite score {score}"
                return bisect_right(cuts, score), ""
        except Exception as exc:  # noqa: BLE001 - a verdict whose fields misbehave
            return 0, f"unusable verdict {describe_value(verdict)} ({type(exc).__name__})"
        return 0, f"unusable verdict of type {type(verdict).__name__}"

    def _read(self, verdicts: Any) -> tuple[int, str, bool]:
        """(mixed-radix index of the signal values, fault note, whole-step fault)."""
        signals = self._signals
        if type(verdicts) is dict and len(verdicts) == len(signals):  # fast path: raw scores
            index = 0
            for name, cuts, base in self._fast:
                value = verdicts.get(name)
                if type(value) is not float or cuts is None or value - value != 0.0:
                    break
                index = index * base + bisect_right(cuts, value)
            else:
                return index, "", False
        if not isinstance(verdicts, Mapping):
            if len(signals) != 1:
                return 0, f"expected a mapping of {len(signals)} signals", True
            verdicts = {signals[0]: verdicts}
        index, note = 0, ""
        for i, name in enumerate(signals):
            band, why = self._value(i, verdicts.get(name, _MISSING))
            if why:
                band, note = self._radix[i] - 1, _join(note, f"{name}: {why}")
            index = index * self._radix[i] + band
        if len(verdicts) > len(signals) or any(k not in signals for k in verdicts):
            unknown = [k for k in verdicts if k not in signals]
            return 0, _join(note, f"unknown signal(s) {describe_value(unknown)}"), True
        return index, note, False

    def _speed_zone(self, speed: Any) -> tuple[int, str]:
        if type(speed) is float and 0.0 <= speed < math.inf:
            return bisect_left(self._speed_cuts, speed), ""
        try:
            value = (
                float(speed)
                if isinstance(speed, numbers.Real) and not isinstance(speed, bool)
                else math.nan
            )
        except Exception:  # noqa: BLE001
            value = math.nan
        if value - value == 0.0 and value >= 0.0:
            return bisect_left(self._speed_cuts, value), ""
        return self._n_speeds - 1, f"unusable speed {describe_value(speed)} (fastest zone)"

    def _all_faulted(self) -> int:
        index = 0
        for base in self._radix:
            index = index * base + base - 1
        return index

    def step(  # type: ignore[override]
        self,
        verdicts: Mapping[str, Any] | Any,
        command: Sequence[float],
        speed: float,
        human: str = "none",
    ) -> Decision:
        """One control step over every signal: the :class:`Decision` with O′; never raises."""
        values, note, everything = self._read(verdicts)
        valid = False
        if type(command) in _FAST_SEQUENCES and len(command) == 3:
            steer, throttle, brake = command
            if type(steer) is float and type(throttle) is float and type(brake) is float:
                valid = not ((steer - steer) or (throttle - throttle) or (brake - brake))
        if not valid:
            steer, throttle, brake, more = read_command(command)
            if more:
                note, everything = _join(note, more), True
        zone, more = self._speed_zone(speed)
        if more:
            note, everything = _join(note, more), True
        h = _HUMAN.get(human) if type(human) is str else None
        if h is None:
            note, everything, h = (
                _join(note, f"unknown human event {describe_value(human)}"),
                True,
                0,
            )
        if everything:
            values = self._all_faulted()
        previous = self._state
        sym = (values * self._n_speeds + zone) * 3 + h
        state, edit, intervened, reason, name, level, mode, cap, floor = self._cells[previous][sym]
        self._state = state
        out = _new(
            Command,
            (steer, throttle if throttle <= cap else cap, brake if brake >= floor else floor),
        )
        if note:
            reason = f"{reason} [{note[:MAX_NOTE_CHARS]}]"
        label = self._labels[values]
        decision = _new(
            Decision,
            (self._step, name, level, mode, label, bool(note), out, edit, intervened, reason),
        )
        self._step += 1
        if intervened or note or state != previous:
            try:
                self.audit.append(decision, escalated=level > self._levels[previous])
            except Exception:  # noqa: BLE001 - a custom audit object; AuditLog never raises
                self.audit_errors += 1
        return decision
