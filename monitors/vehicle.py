"""Vehicle-state signals a real car has from localization and odometry, one online stage each.

Every stage reads a :class:`VehicleReading` (fields, units and signs in ``docs/signals.md``)
through ``update(reading) -> score`` (higher is worse, ≥ 0) and sets ``raw`` (the signed
quantity); wrap it in :class:`~deepguard.monitors.signals.SignalMonitor` for verdicts, bands and
save/load. A reading a stage cannot use (a missing, non-numeric or non-finite field, ``dt`` or
``lane_half_width`` ≤ 0, ``speed`` < 0) raises :class:`SignalInputError`, which the monitor's
``step`` turns into a fault verdict; the rate stages then forget the previous reading (a rate
across a gap of unknown length would be wrong) and the oscillation stage skips it.

- :class:`CrossTrackError`: ``|cte|`` (m).
- :class:`DriftRate`: ``d|cte|/dt`` (m/s, positive away from the centreline); score its
  positive part. The first reading after a reset has rate 0.
- :class:`TimeToLineCrossing`: TLC = distance to the nearer lane edge / lateral speed towards
  it (s; ``inf`` when moving away or not moving laterally, 0 on or past the edge); score
  ``1 / max(TLC, dt)`` (s⁻¹, 0 when TLC is infinite). The lateral speed is ``d cte / dt``, so the
  first reading after a reset has TLC ``inf``.
- :class:`HeadingError`: ``|heading_error|`` wrapped to [0, π] (rad).
- :class:`SteeringOscillation`: over the last ``window`` readings, the number of sign changes of
  the steering (readings with ``|steering| <= deadband`` skipped) or its standard deviation.

The module imports neither torch nor the testbed.

>>> tlc = TimeToLineCrossing()
>>> r = VehicleReading(cte=1.0, heading_error=0.0, speed=10.0, steering=0.0, dt=0.1,
...                    lane_half_width=3.0)
>>> tlc.update(r), tlc.update(r._replace(cte=1.5)), tlc.raw   # 1.5 m to go at 5 m/s
(0.0, 3.3333333333333335, 0.3)
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np

from .errors import SignalError, SignalInputError

__all__ = [
    "CrossTrackError",
    "DriftRate",
    "HeadingError",
    "SteeringOscillation",
    "TimeToLineCrossing",
    "VehicleReading",
    "reading_from_state",
]


class VehicleReading(NamedTuple):
    """One reading of the vehicle's state (``docs/signals.md`` §2 has every field's unit and
    sign convention).

    >>> VehicleReading(0.5, 0.02, 12.0, -0.1, 0.02, 6.67).cte
    0.5
    """

    #: Signed cross-track error to the lane centreline, m; positive: left of the centreline.
    cte: float
    #: Heading minus the lane direction, rad (any angle; wrapped by the stage); positive: CCW.
    heading_error: float
    #: Speed over ground, m/s, ≥ 0.
    speed: float
    #: The steering command the ADS issued at this step (CarRacing: −1 full left … +1 right).
    steering: float
    #: Time since the previous reading, s, > 0.
    dt: float
    #: Distance from the centreline to the lane edge, m, > 0 (CarRacing: 40/6 ≈ 6.67 m).
    lane_half_width: float


def reading_from_state(state: Any, steering: float, dt: float, half_width: float) -> VehicleReading:
    """A reading from the testbed's ``VehicleState`` (or anything with ``cte``,
    ``heading_error`` and ``speed``): the converter the testbed uses, e.g.
    ``reading_from_state(sim.state(), action[0], 1 / FPS, ROAD_HALF_WIDTH)``.

    >>> from types import SimpleNamespace
    >>> reading_from_state(SimpleNamespace(cte=-1.0, heading_error=0.1, speed=8.0), 0.2, 0.02,
    ...                    6.67).cte
    -1.0
    """
    return VehicleReading(
        cte=float(state.cte),
        heading_error=float(state.heading_error),
        speed=float(state.speed),
        steering=float(steering),
        dt=float(dt),
        lane_half_width=float(half_width),
    )


def _number(value: Any, what: str, *, positive: bool = False) -> float:
    """``value`` as a finite float (``SignalInputError`` else; ``positive``: also > 0)."""
    if type(value) is not float:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise SignalInputError(f"{what} is {type(value).__name__}, not a number")
        value = float(value)
    if value - value != 0.0:
        raise SignalInputError(f"{what} is {value} (not finite)")
    if positive and not value > 0.0:
        raise SignalInputError(f"{what} is {value}, must be > 0")
    return value


def _field(reading: Any, name: str, *, positive: bool = False) -> float:
    try:
        value = getattr(reading, name)
    except Exception:  # noqa: BLE001 - any object may be stepped
        raise SignalInputError(
            f"expected a VehicleReading, got {type(reading).__name__} without {name!r}"
        ) from None
    return _number(value, name, positive=positive)


class _VehicleStage:
    """Shared plumbing: ``raw``, ``config`` (the constructor's keywords), ``from_config``."""

    kind: ClassVar[str]

    def __init__(self) -> None:
        self.raw = math.nan

    def config(self) -> dict[str, Any]:
        """The constructor's parameters (saved in ``signal.json``)."""
        return {}

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> _VehicleStage:
        """Rebuild a saved stage."""
        return cls(**config)

    def reset(self) -> None:
        """Start a new run."""
        self.raw = math.nan


class CrossTrackError(_VehicleStage):
    """``|cte|`` in metres; ``raw`` the signed cte.

    >>> CrossTrackError().update(VehicleReading(-0.4, 0.0, 5.0, 0.0, 0.02, 6.67))
    0.4
    """

    kind = "cross_track_error"

    def update(self, reading: Any) -> float:
        """Score of one reading."""
        self.raw = _field(reading, "cte")
        return abs(self.raw)


class _DifferencingStage(_VehicleStage):
    """A stage that differences consecutive readings: it keeps the previous one (forgotten on
    reset and after an unusable reading)."""

    def __init__(self) -> None:
        super().__init__()
        self._previous: float | None = None

    def reset(self) -> None:
        """Start a new run."""
        super().reset()
        self._previous = None


class DriftRate(_DifferencingStage):
    """``d|cte|/dt`` in m/s (``raw``; positive: drifting away from the centreline); the score
    is its positive part. 0 on the first reading after a reset.

    >>> d, r = DriftRate(), VehicleReading(1.0, 0.0, 5.0, 0.0, 0.5, 6.67)
    >>> d.update(r), d.update(r._replace(cte=-1.5)), d.update(r._replace(cte=-1.0)), d.raw
    (0.0, 1.0, 0.0, -1.0)
    """

    kind = "drift_rate"

    def update(self, reading: Any) -> float:
        """Score of one reading."""
        try:
            offset = abs(_field(reading, "cte"))
            dt = _field(reading, "dt", positive=True)
        except SignalInputError:
            self._previous = None
            raise
        previous, self._previous = self._previous, offset
        self.raw = 0.0 if previous is None else (offset - previous) / dt
        return self.raw if self.raw > 0.0 else 0.0


class TimeToLineCrossing(_DifferencingStage):
    """Time to cross the nearer lane edge (``raw``, s) and its score ``1 / max(TLC, dt)``
    (module doc). At ``cte == 0`` both edges are nearest: any lateral motion approaches one.

    >>> t, r = TimeToLineCrossing(), VehicleReading(-1.0, 0.0, 5.0, 0.0, 0.1, 3.0)
    >>> t.update(r), t.update(r._replace(cte=-0.9)), t.raw   # moving back to the centre
    (0.0, 0.0, inf)
    """

    kind = "time_to_line_crossing"

    def update(self, reading: Any) -> float:
        """Score of one reading."""
        try:
            cte = _field(reading, "cte")
            dt = _field(reading, "dt", positive=True)
            half_width = _field(reading, "lane_half_width", positive=True)
        except SignalInputError:
            self._previous = None
            raise
        previous, self._previous = self._previous, cte
        distance = half_width - abs(cte)
        if distance <= 0.0:
            self.raw = 0.0
            return 1.0 / dt
        lateral = 0.0 if previous is None else (cte - previous) / dt
        towards = abs(lateral) if cte == 0.0 else (lateral if cte > 0.0 else -lateral)
        if towards <= 0.0:
            self.raw = math.inf
            return 0.0
        self.raw = distance / towards
        return 1.0 / (self.raw if self.raw > dt else dt)


class HeadingError(_VehicleStage):
    """``|heading_error|`` wrapped to [0, π] rad; ``raw`` the wrapped signed error.

    >>> r = VehicleReading(0.0, 2 * math.pi - 0.1, 5.0, 0.0, 0.02, 6.67)
    >>> round(HeadingError().update(r), 6)
    0.1
    """

    kind = "heading_error"

    def update(self, reading: Any) -> float:
        """Score of one reading."""
        self.raw = math.remainder(_field(reading, "heading_error"), math.tau)
        return abs(self.raw)


class SteeringOscillation(_VehicleStage):
    """Steering oscillation over the last ``window`` readings: ``measure="sign_changes"``
    counts sign changes (readings with ``|steering| <= deadband`` skipped), ``"std"`` is the
    population standard deviation (0 for one reading). ``raw`` is the score.

    >>> osc, r = SteeringOscillation(window=4), VehicleReading(0.0, 0.0, 5.0, 0.0, 0.02, 6.67)
    >>> [osc.update(r._replace(steering=s)) for s in (0.2, -0.1, 0.0, 0.3, 0.3, 0.3)]
    [0.0, 1.0, 1.0, 2.0, 1.0, 0.0]
    """

    kind = "steering_oscillation"

    def __init__(
        self,
        window: int = 25,
        measure: Literal["sign_changes", "std"] = "sign_changes",
        deadband: float = 0.0,
    ) -> None:
        super().__init__()
        if isinstance(window, bool) or not isinstance(window, int) or window < 2:
            raise SignalError(f"window must be an integer ≥ 2, got {window!r}")
        if measure not in ("sign_changes", "std"):
            raise SignalError(f"measure must be 'sign_changes' or 'std', got {measure!r}")
        if not (isinstance(deadband, (int, float)) and 0.0 <= deadband < math.inf):
            raise SignalError(f"deadband must be a finite number ≥ 0, got {deadband!r}")
        self.window, self.measure, self.deadband = window, measure, float(deadband)
        self._values: deque[float] = deque(maxlen=window)

    def config(self) -> dict[str, Any]:
        """The constructor's parameters."""
        return {"window": self.window, "measure": self.measure, "deadband": self.deadband}

    def reset(self) -> None:
        """Start a new run."""
        super().reset()
        self._values.clear()

    def update(self, reading: Any) -> float:
        """Score of one reading."""
        self._values.append(_field(reading, "steering"))
        values = self._values
        if self.measure == "std":
            mean = sum(values) / len(values)
            self.raw = math.sqrt(sum((v - mean) ** 2 for v in values) / len(values))
            return self.raw
        changes, last, band = 0, 0.0, self.deadband
        for v in values:
            if v > band or v < -band:
                if last and (last > 0.0) != (v > 0.0):
                    changes += 1
                last = v
        self.raw = float(changes)
        return self.raw
