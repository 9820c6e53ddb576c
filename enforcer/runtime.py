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
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence
from typing import Any, NamedTuple

from deepguard.specs import EnforcerError, ResolvedBands, Verdict

from .audit import AuditLog
from .automaton import Automaton
from .edits import Command, Edit

_HUMAN = {"none": 0, "takeover": 1, "reengage": 2}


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
    score (``float``; needs ``bands``)), the ADS command (steer, throttle, brake) and the speed,
    and returns a :class:`Decision` whose ``command`` is O′. Bad input never raises: a NaN
    score, an unknown band, a non-finite command are treated as a monitor fault (the spec's
    fail-safe band) and recorded in :attr:`audit`.
    """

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
        self._stop_speed = automaton.spec.timing.stop_speed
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
        """Zone index, fault flag and a fault note for any accepted verdict form."""
        if isinstance(verdict, int) and not isinstance(verdict, bool):  # a band index
            if 0 <= verdict < self._n_zones:
                return verdict, False, ""
            return 0, True, f"band index {verdict} out of range"
        if isinstance(verdict, float):  # a score (numpy floats included)
            if self._cuts is None:
                return 0, True, "a score was given but the enforcer has no band thresholds"
            if verdict != verdict or verdict in (math.inf, -math.inf):
                return 0, True, f"non-finite score {verdict}"
            return bisect_right(self._cuts, verdict), False, ""
        if isinstance(verdict, Verdict):
            band = verdict.zone
            if verdict.fault:
                return 0, True, verdict.reason or "monitor fault"
            if isinstance(band, int) and 0 <= band < self._n_zones:
                return band, False, ""
            return 0, True, f"verdict band {band!r} out of range"
        if isinstance(verdict, str):
            if verdict in self._zones:
                return self._zones.index(verdict), False, ""
            return 0, True, f"unknown band {verdict!r}"
        if verdict is None:
            return 0, True, "no verdict"
        zone = getattr(verdict, "zone", None)
        if zone is not None:  # a verdict-like object from another monitor implementation
            if getattr(verdict, "fault", False):
                return 0, True, str(getattr(verdict, "reason", "")) or "monitor fault"
            return self._zone(zone)
        if hasattr(verdict, "__index__"):  # numpy integers: a band index
            return self._zone(int(verdict.__index__()))
        if hasattr(verdict, "__float__"):  # numpy float32 and friends: a score
            return self._zone(float(verdict))
        return 0, True, f"unusable verdict of type {type(verdict).__name__}"

    def step(
        self,
        verdict: Verdict | float | int | str | None,
        command: Sequence[float],
        speed: float,
        human: str = "none",
    ) -> Decision:
        """One control step: returns the :class:`Decision` with O′ in ``.command``."""
        if type(verdict) is float and self._cuts is not None and verdict - verdict == 0.0:
            zone, fault, note = bisect_right(self._cuts, verdict), False, ""
        else:
            zone, fault, note = self._zone(verdict)
        try:
            steer, throttle, brake = command
            steer, throttle, brake = float(steer), float(throttle), float(brake)
        except (TypeError, ValueError):
            steer, throttle, brake = 0.0, 0.0, 1.0
            fault, note = True, f"malformed command {command!r}"
        if (steer - steer) or (throttle - throttle) or (brake - brake):  # NaN or inf
            fault, note = True, f"non-finite command {(steer, throttle, brake)!r}"
            steer = steer if math.isfinite(steer) else 0.0
            throttle = throttle if math.isfinite(throttle) else 0.0
            brake = brake if math.isfinite(brake) else 1.0
        h = 0 if human == "none" else _HUMAN.get(human)
        if h is None:
            fault, note, h = True, f"unknown human event {human!r}", 0
        previous = self._state
        sym = ((zone * 2 + (speed <= self._stop_speed)) * 3 + h) * 2 + fault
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
            reason = f"{reason} [{note}]"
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
            self.audit.append(decision)
        return decision
