"""The expert driver of the highway testbed: lane keeping (a PD on the lateral offset and the
heading) and adaptive cruise control (the Intelligent Driver Model on the gap and closing speed
to the vehicle ahead), both read from the simulator's state as a car's localization and radar
would give them. It produces the behaviour-cloning data and is the human after a hand-over.

>>> from deepguard.testbed.highway.env import HighwayState
>>> inf = float("inf")
>>> free = HighwayState(25.0, 0.0, 0.0, inf, 0.0, inf, inf, False, True)
>>> expert = LaneKeepingACC()
>>> steer, throttle, brake = expert.act(free)
>>> float(steer), float(brake) + 0.0
(0.0, 0.0)
>>> close = free._replace(gap=15.0, closing_speed=5.0, ttc=3.0, headway=0.6)
>>> bool(expert.act(close)[2] > 0.5)  # brakes for a slower car 15 m ahead
True
>>> bool(expert.act(free._replace(offset=0.5))[0] > 0)  # left of the centre: steers right
True
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .env import HighwayConfig, HighwayState

__all__ = ["ExpertConfig", "LaneKeepingACC", "idm_acceleration"]


class ExpertConfig(BaseModel):
    """The expert's gains and its Intelligent Driver Model parameters."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    #: Desired heading per metre of lateral offset (rad/m), and heading gain (steer per rad).
    offset_gain: float = Field(0.2, gt=0)
    heading_gain: float = Field(0.8, gt=0)
    #: IDM: desired speed, time headway, standstill gap, max acceleration, comfortable braking.
    desired_speed: float = Field(25.0, gt=0)
    time_headway: float = Field(1.5, gt=0)
    min_gap: float = Field(6.0, ge=0)
    max_accel: float = Field(2.0, gt=0)
    comfort_brake: float = Field(3.0, gt=0)


def idm_acceleration(speed: float, gap: float, closing: float, cfg: ExpertConfig) -> float:
    """The Intelligent Driver Model's acceleration (m/s²) at ``speed`` with ``gap`` (m) to a
    lead vehicle approached at ``closing`` m/s (``gap = inf``: free road).

    >>> round(idm_acceleration(25.0, float("inf"), 0.0, ExpertConfig()), 6)
    0.0
    """
    free = 1.0 - (max(speed, 0.0) / cfg.desired_speed) ** 4
    if not math.isfinite(gap):
        return cfg.max_accel * free
    wanted = cfg.min_gap + max(
        0.0,
        speed * cfg.time_headway
        + speed * closing / (2.0 * math.sqrt(cfg.max_accel * cfg.comfort_brake)),
    )
    return cfg.max_accel * (free - (wanted / max(gap, 0.5)) ** 2)


class LaneKeepingACC:
    """Lane keeping + adaptive cruise control from a :class:`HighwayState` (module doc):
    ``act(state) -> (steer, throttle, brake)`` in the :class:`HighwayDrive` action space."""

    def __init__(self, config: ExpertConfig | None = None, env: HighwayConfig | None = None):
        self.config = config or ExpertConfig()
        self.env = env or HighwayConfig()

    def reset(self) -> None:
        """The expert is stateless."""

    def act(self, state: HighwayState) -> np.ndarray:
        """The expert's command for ``state``."""
        c, e = self.config, self.env
        wanted_heading = -c.offset_gain * state.offset
        steering = -c.heading_gain * (wanted_heading - state.heading_error)  # + turns right
        steer = float(np.clip(steering / e.max_steering, -1.0, 1.0))
        accel = idm_acceleration(state.speed, state.gap, state.closing_speed, c)
        throttle = float(np.clip(accel / e.max_accel, 0.0, 1.0))
        brake = float(np.clip(-accel / e.max_brake, 0.0, 1.0))
        return np.array([steer, throttle, brake], dtype=np.float64)
