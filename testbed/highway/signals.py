"""The highway signals a real car has, as :class:`~deepguard.monitors.signals.SignalMonitor`
stages (``update(reading) -> score``, higher is worse, ``raw`` the quantity behind it):

- ``ttc`` (:class:`TimeToCollision`): 1 / TTC to the vehicle ahead in the car's path (s⁻¹;
  0 when not closing in or nothing ahead), ``raw`` the TTC (s).
- ``headway`` (:class:`TimeHeadway`): 1 / time headway (s⁻¹; 0 with nothing ahead),
  ``raw`` the headway (s).
- ``offset``: |lateral offset| from the lane centre (m), the monitors' own
  :class:`~deepguard.monitors.vehicle.CrossTrackError` on the reading's ``cte``.
- ``uncertainty``: MC-dropout spread of the ADS's acceleration
  (:class:`~deepguard.monitors.uncertainty.MCDropout`), on the observation.
- ``novelty``: the camera autoencoder's score (:class:`CameraView` hands a
  :class:`~deepguard.monitors.Monitor` the current grayscale frame of the observation).

:class:`HighwayReading` is the vehicle reading of a step: a
:class:`~deepguard.monitors.vehicle.VehicleReading`'s fields plus the radar's.

>>> inf = float("inf")
>>> r = HighwayReading(cte=0.3, heading_error=0.0, speed=25.0, steering=0.0, dt=0.2,
...                    lane_half_width=2.0, gap=20.0, closing_speed=10.0, ttc=2.0, headway=0.8)
>>> TimeToCollision().update(r), TimeHeadway().update(r)
(0.5, 1.25)
>>> TimeToCollision().update(r._replace(ttc=inf, closing_speed=-1.0))
0.0
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from deepguard.monitors.errors import SignalInputError
from deepguard.monitors.signals import SignalMonitor, register_stage_kind
from deepguard.monitors.vehicle import CrossTrackError

from .env import HighwayState

__all__ = [
    "VEHICLE_SIGNALS",
    "CameraView",
    "HighwayReading",
    "TimeHeadway",
    "TimeToCollision",
    "reading_of",
    "vehicle_monitor",
]


class HighwayReading(NamedTuple):
    """One step's vehicle reading (m, m/s, s; ``cte``: the lateral offset, + left)."""

    cte: float
    heading_error: float
    speed: float
    steering: float
    dt: float
    lane_half_width: float
    gap: float
    closing_speed: float
    ttc: float
    headway: float


def reading_of(
    state: HighwayState, steering: float, dt: float, lane_half_width: float
) -> HighwayReading:
    """The reading of a :class:`~deepguard.testbed.highway.env.HighwayState`.

    >>> s = HighwayState(20.0, -0.4, 0.0, 30.0, 5.0, 6.0, 1.5, False, True)
    >>> reading_of(s, 0.1, 0.2, 2.0).ttc
    6.0
    """
    return HighwayReading(
        cte=state.offset,
        heading_error=state.heading_error,
        speed=state.speed,
        steering=float(steering),
        dt=float(dt),
        lane_half_width=float(lane_half_width),
        gap=state.gap,
        closing_speed=state.closing_speed,
        ttc=state.ttc,
        headway=state.headway,
    )


def _time(reading: Any, name: str) -> float:
    """A time field (s) of the reading: a number > 0 or ``inf``; SignalInputError else."""
    try:
        value = float(getattr(reading, name))
    except (AttributeError, TypeError, ValueError):
        raise SignalInputError(f"the reading has no numeric {name!r}") from None
    if math.isnan(value) or value < 0.0:
        raise SignalInputError(f"{name} is {value}: must be ≥ 0 or inf")
    return value


class _InverseTime:
    """Shared plumbing of the inverse-time stages: ``raw``, ``config``, ``reset``."""

    kind = ""
    field = ""

    def __init__(self, floor: float = 0.05) -> None:
        #: Times below ``floor`` (s) score as ``floor`` (a collision would be infinite).
        self.floor = float(floor)
        self.raw = math.nan

    def reset(self) -> None:
        """Start a new run."""
        self.raw = math.nan

    def config(self) -> dict[str, Any]:
        """The stage's parameters."""
        return {"floor": self.floor}

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> _InverseTime:
        """Rebuild a stage from :meth:`config`."""
        return cls(**config)

    def update(self, reading: Any) -> float:
        """1 / the reading's time (0 for ``inf``)."""
        self.raw = _time(reading, self.field)
        return 0.0 if math.isinf(self.raw) else 1.0 / max(self.raw, self.floor)


class TimeToCollision(_InverseTime):
    """1 / TTC (module doc)."""

    kind = "time_to_collision"
    field = "ttc"


class TimeHeadway(_InverseTime):
    """1 / time headway (module doc)."""

    kind = "time_headway"
    field = "headway"


# saved highway signal monitors load like the library's (SignalMonitor.load)
register_stage_kind("time_to_collision", f"{__name__}:TimeToCollision")
register_stage_kind("time_headway", f"{__name__}:TimeHeadway")

#: The vehicle signals of the highway testbed and their stage factories.
VEHICLE_SIGNALS: dict[str, Any] = {
    "ttc": TimeToCollision,
    "headway": TimeHeadway,
    "offset": CrossTrackError,
}


def vehicle_monitor(name: str) -> SignalMonitor:
    """A fresh, unbanded monitor of vehicle signal ``name``.

    >>> vehicle_monitor("ttc").name
    'ttc'
    """
    return SignalMonitor(VEHICLE_SIGNALS[name](), name=name)


class CameraView:
    """A camera monitor fed the current frame of an observation: ``step(obs)`` gives
    ``monitor.step(obs["camera"][..., 1:2])`` (96 × 96 × 1); ``bands`` are the monitor's."""

    def __init__(self, monitor: Any) -> None:
        self.monitor = monitor

    @property
    def bands(self) -> Any:
        """The wrapped monitor's bands."""
        return self.monitor.bands

    def reset(self) -> None:
        """Start a new run."""
        self.monitor.reset()

    def step(self, obs: Any) -> Any:
        """The monitor's verdict on the current camera frame."""
        return self.monitor.step(current_frame(obs))


def current_frame(obs: Any) -> np.ndarray:
    """The current grayscale frame of an observation, 96 × 96 × 1 (what the camera monitors
    are trained on).

    >>> current_frame({"camera": np.zeros((96, 96, 2), np.uint8)}).shape
    (96, 96, 1)
    """
    return np.asarray(obs["camera"])[..., 1:2]
