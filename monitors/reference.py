"""Reference disagreement: the ADS's steering command against a reference controller that
drives on the lane-level map and the localization pose, not on the camera.

What a real car needs to compute it, each step:

- a **lane-level map**: the lane centreline as a polyline (world frame, metres);
- **localization**: the vehicle's pose in that frame (x, y in m; heading in rad, counter-clockwise
  from +x, the direction of travel) and its speed;
- the **ADS's command**: the steering it issued at this step.

The reading is a :class:`MapReading`: every field of
:class:`~deepguard.monitors.vehicle.VehicleReading` (so the vehicle-state stages read it as
they read a ``VehicleReading``) plus the pose and ``path``, the centreline ahead of the car
from its projection on the centreline, in the direction of travel (what a map lookup at the
localized pose gives). :class:`PurePursuit` steers towards the point of ``path`` one lookahead
ahead; :class:`ReferenceDisagreement` scores ``|ADS − reference|`` in command units.

The module imports neither torch nor the testbed.

>>> straight = np.array([[0.0, 0.0], [50.0, 0.0]])
>>> r = MapReading(cte=0.0, heading_error=0.0, speed=15.0, steering=0.3, dt=0.02,
...                lane_half_width=6.67, x=0.0, y=0.0, heading=0.0, path=straight)
>>> PurePursuit().steer(r), ReferenceDisagreement().update(r)
(0.0, 0.3)
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, ClassVar, NamedTuple

import numpy as np

from .errors import SignalError, SignalInputError
from .vehicle import _field, _VehicleStage

__all__ = ["MapReading", "PurePursuit", "ReferenceDisagreement", "disagreement"]


class MapReading(NamedTuple):
    """A :class:`~deepguard.monitors.vehicle.VehicleReading`'s six fields, then the pose and
    the map's centreline ahead (``docs/signals.md`` §3.3).

    >>> MapReading(0.5, 0.0, 12.0, 0.1, 0.02, 6.67, 1.0, 2.0, 0.0, np.zeros((2, 2))).x
    1.0
    """

    cte: float
    heading_error: float
    speed: float
    steering: float
    dt: float
    lane_half_width: float
    #: Position in the map's frame, m.
    x: float
    #: Position in the map's frame, m.
    y: float
    #: Direction of travel, rad, counter-clockwise from the map's +x axis.
    heading: float
    #: The centreline ahead: (k ≥ 2, 2) points, m, from the car's projection on it onwards.
    path: Any


def _path(reading: Any) -> np.ndarray:
    """The reading's ``path`` as a finite (k ≥ 2, 2) float array."""
    try:
        raw = reading.path
    except AttributeError:
        raise SignalInputError(
            f"expected a MapReading, got {type(reading).__name__} without 'path' (the "
            "centreline ahead from the lane-level map)"
        ) from None
    try:
        path = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        raise SignalInputError(f"path is {type(raw).__name__}, not (k, 2) points") from None
    if path.ndim != 2 or path.shape[1] != 2 or len(path) < 2:
        raise SignalInputError(f"path has shape {path.shape}, expected (k >= 2, 2)")
    if not np.isfinite(path).all():
        raise SignalInputError("path has a non-finite point")
    return path


def _pose(reading: Any, name: str) -> float:
    """A pose field of a map reading (finite float; :class:`SignalInputError` else)."""
    if not hasattr(reading, name):
        raise SignalInputError(
            f"expected a MapReading, got {type(reading).__name__} without {name!r} (the pose)"
        )
    return _field(reading, name)


def point_along(path: np.ndarray, distance: float) -> np.ndarray:
    """The point ``distance`` metres along the polyline ``path`` from its first point (its last
    point when the polyline is shorter).

    >>> point_along(np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]]), 5.0).tolist()
    [3.0, 2.0]
    """
    seg = np.diff(path, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    remaining = distance
    for i, length in enumerate(lengths):
        if remaining <= length and length > 0.0:
            return path[i] + seg[i] * (remaining / length)
        remaining -= length
    return path[-1]


class PurePursuit:
    """Geometric pure pursuit on the map's centreline: the target is ``lookahead +
    lookahead_per_speed · speed`` metres along ``path``; the steering angle is
    ``atan(2 · wheelbase · sin α / ℓ)`` (α: the target's bearing from the heading, ℓ: its
    distance), as a command ``−gain · angle / max_angle`` clipped to [−1, 1] (CarRacing:
    −1 full left; ``sign=+1`` for a positive-left ADS).

    The defaults are the testbed's reference: a longer lookahead (6 m + 0.25 s · v) and a
    softer gain (≈ 1.5 α at 20 m/s) than the training expert (3 m + 0.15 s · v, 3 α), so that
    the reference is not the controller the ADS imitated.

    >>> pp = PurePursuit()
    >>> left = np.array([[0.0, 0.0], [10.0, 5.0]])   # the lane bends to the left
    >>> pp.steer(MapReading(0.0, 0.0, 10.0, 0.0, 0.02, 6.67, 0.0, 0.0, 0.0, left)) < 0
    True
    """

    def __init__(
        self,
        lookahead: float = 6.0,
        lookahead_per_speed: float = 0.25,
        gain: float = 1.0,
        wheelbase: float = 3.24,
        max_angle: float = 0.4,
        sign: float = -1.0,
    ) -> None:
        params = {"lookahead": lookahead, "gain": gain, "wheelbase": wheelbase}
        params["max_angle"] = max_angle
        for what, value in params.items():
            if not (isinstance(value, (int, float)) and 0.0 < value < math.inf):
                raise SignalError(f"{what} must be a finite number > 0, got {value!r}")
        if not (isinstance(lookahead_per_speed, (int, float)) and 0 <= lookahead_per_speed < 10):
            raise SignalError(f"lookahead_per_speed must be in [0, 10), got {lookahead_per_speed}")
        if sign not in (-1.0, 1.0):
            raise SignalError(f"sign must be -1 or +1, got {sign!r}")
        self.lookahead, self.lookahead_per_speed = float(lookahead), float(lookahead_per_speed)
        self.gain, self.wheelbase = float(gain), float(wheelbase)
        self.max_angle, self.sign = float(max_angle), float(sign)

    def config(self) -> dict[str, float]:
        """The constructor's parameters."""
        keys = ("lookahead", "lookahead_per_speed", "gain", "wheelbase", "max_angle", "sign")
        return {k: getattr(self, k) for k in keys}

    def steer(self, reading: Any) -> float:
        """The reference command for ``reading``'s pose, speed and ``path``
        (:class:`SignalInputError` for a reading it cannot use)."""
        path = _path(reading)
        x, y, heading = (_pose(reading, name) for name in ("x", "y", "heading"))
        speed = _field(reading, "speed")
        if speed < 0.0:
            raise SignalInputError(f"speed is {speed}, must be >= 0")
        ahead = self.lookahead + self.lookahead_per_speed * speed
        tx, ty = point_along(path, ahead)
        dx, dy = tx - x, ty - y
        distance = math.hypot(dx, dy)
        if distance < 1e-6:
            return 0.0
        alpha = math.remainder(math.atan2(dy, dx) - heading, math.tau)
        angle = math.atan2(2.0 * self.wheelbase * math.sin(alpha), distance)
        command = self.sign * self.gain * angle / self.max_angle
        return 1.0 if command > 1.0 else (-1.0 if command < -1.0 else command + 0.0)


def disagreement(a: float, b: float) -> float:
    """``|a − b|`` of two steering commands, each clipped to [−1, 1] first: symmetric, in
    [0, 2].

    >>> disagreement(0.2, -0.5), disagreement(3.0, 0.0)
    (0.7, 1.0)
    """

    def clip(v: float) -> float:
        return 1.0 if v > 1.0 else (-1.0 if v < -1.0 else v)

    return abs(clip(a) - clip(b))


class ReferenceDisagreement(_VehicleStage):
    """The ADS's steering (``reading.steering``) against :class:`PurePursuit` on the map:
    the score is the mean of ``disagreement(ads, reference)`` over the last ``window``
    readings (in [0, 2], command units); ``raw`` the signed ``ads − reference`` of this reading
    (clipped commands); ``reference`` the last reference command. A reading it cannot use
    (no pose, no path, a bad field) raises :class:`SignalInputError` and is left out of the
    window.

    >>> stage = ReferenceDisagreement(window=2)
    >>> r = MapReading(0.0, 0.0, 15.0, 0.4, 0.02, 6.67, 0.0, 0.0, 0.0,
    ...                np.array([[0.0, 0.0], [40.0, 0.0]]))
    >>> stage.update(r), stage.update(r._replace(steering=0.0)), stage.raw
    (0.4, 0.2, 0.0)
    """

    kind: ClassVar[str] = "reference_disagreement"

    def __init__(self, window: int = 1, **pure_pursuit: Any) -> None:
        super().__init__()
        if isinstance(window, bool) or not isinstance(window, int) or window < 1:
            raise SignalError(f"window must be an integer >= 1, got {window!r}")
        self.window = window
        self.controller = PurePursuit(**pure_pursuit)
        self.reference = math.nan
        self._values: deque[float] = deque(maxlen=window)

    def config(self) -> dict[str, Any]:
        """The constructor's parameters (the window and the controller's)."""
        return {"window": self.window, **self.controller.config()}

    def reset(self) -> None:
        """Start a new run."""
        super().reset()
        self.reference = math.nan
        self._values.clear()

    def update(self, reading: Any) -> float:
        """Score of one reading."""
        ads = _field(reading, "steering")
        reference = self.controller.steer(reading)
        clipped = 1.0 if ads > 1.0 else (-1.0 if ads < -1.0 else ads)
        self.reference, self.raw = reference, clipped - reference
        self._values.append(abs(self.raw))
        return sum(self._values) / len(self._values)
