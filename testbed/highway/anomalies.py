"""Anomalies that push the highway ADS out of its competence, ramped like the CarRacing ones
(:class:`deepguard.testbed.anomalies.Ramp`): an intensity in [0, 1] over control steps.

- **weather on the rendered view** (``fog``, ``rain``, ``snow``, ``night``): the CarRacing
  testbed's own effects (:class:`deepguard.testbed.anomalies.AnomalyInjector`) applied to the
  grayscale frame (copied to three channels and back).
- **sensor faults** (``noise``: Gaussian pixel noise up to σ = 70 grey levels; ``freeze``: the
  camera repeats its last frame with probability up to 0.9 a step).
- **aggressive traffic** (``brakecheck``: the vehicle ahead in the car's path brakes hard, at a
  rate up to 0.3 a step once none is braking; ``cutin``: a vehicle 4–25 m ahead in a
  neighbouring lane swerves into the car's lane, at a rate up to 0.2 a step).

:meth:`Anomaly.view` and :meth:`Anomaly.traffic` are the two hooks of
:class:`~deepguard.testbed.highway.env.HighwayDrive`. Everything is seeded.

>>> from deepguard.testbed.anomalies import Ramp
>>> fog = Anomaly(AnomalySpec(kind="fog"), Ramp(start=0, duration=1), seed=1)
>>> frame = np.full((96, 96), 100, np.uint8)
>>> int(fog.view(frame, step=5).mean()) > 150
True
>>> AnomalySpec(kind="brakecheck", intensity=0.5).label, AnomalySpec(kind="cutin").group
('brakecheck@0.5', 'traffic')
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from deepguard.testbed.anomalies import AnomalyConfig, AnomalyInjector, Ramp

__all__ = ["KINDS", "Anomaly", "AnomalySpec"]

Kind = Literal["fog", "rain", "snow", "night", "noise", "freeze", "brakecheck", "cutin"]
#: Every anomaly kind, by group.
KINDS: dict[str, tuple[str, ...]] = {
    "weather": ("fog", "rain", "snow", "night"),
    "sensor": ("noise", "freeze"),
    "traffic": ("brakecheck", "cutin"),
}


class AnomalySpec(BaseModel):
    """One anomaly of a campaign: its kind and the intensity its ramp ends at."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    kind: Kind
    intensity: float = Field(1.0, gt=0, le=1)

    @property
    def label(self) -> str:
        """``fog@1``: the kind and the final intensity."""
        return f"{self.kind}@{self.intensity:g}"

    @property
    def group(self) -> str:
        """``weather``, ``sensor`` or ``traffic``."""
        return next(g for g, kinds in KINDS.items() if self.kind in kinds)


class Anomaly:
    """An :class:`AnomalySpec` ramped by ``ramp`` (its ``hi`` scaled by the intensity) with
    its own random stream: ``view(frame, step)`` and ``traffic(env, step)``."""

    def __init__(self, spec: AnomalySpec, ramp: Ramp, seed: int = 0) -> None:
        self.spec, self.seed = spec, int(seed)
        self.ramp = ramp.model_copy(update={"hi": ramp.hi * spec.intensity})
        self._injector: AnomalyInjector | None = None
        if spec.group == "weather":
            config = AnomalyConfig(kind=spec.kind, ramp=self.ramp, seed=self.seed)
            self._injector = AnomalyInjector(config)
        self.reset()

    def reset(self) -> None:
        """Restart the random stream and forget the traffic events."""
        self.rng = np.random.default_rng([self.seed, 11])
        if self._injector is not None:
            self._injector.reset()
        self._last: np.ndarray | None = None
        self._braking: dict[int, tuple[Any, float, int]] = {}

    def intensity(self, step: int) -> float:
        """The ramped intensity at control ``step``."""
        return self.ramp.at(step)

    # ----------------------------------------------------------------- the camera
    def view(self, frame: np.ndarray, step: int) -> np.ndarray:
        """``frame`` (grayscale H × W uint8) as the camera delivers it at ``step``."""
        i = self.intensity(step)
        kind = self.spec.kind
        if self._injector is not None:
            rgb = np.repeat(frame[..., None], 3, axis=-1)
            out = self._injector(rgb, step)
            return out.mean(axis=-1).round().astype(np.uint8)
        if kind == "noise" and i > 0:
            noise = self.rng.normal(0.0, 70.0 * i, frame.shape)
            return np.clip(frame + noise, 0, 255).astype(np.uint8)
        if kind == "freeze":
            if self._last is not None and i > 0 and self.rng.random() < 0.9 * i:
                return self._last
            self._last = frame
        return frame

    # ----------------------------------------------------------------- the traffic
    def traffic(self, env: Any, step: int) -> None:
        """Act on highway-env's traffic (the unwrapped ``env``) before ``step``."""
        i = self.intensity(step)
        self._release(env)
        if i <= 0 or self.spec.group != "traffic":
            return
        if self.spec.kind == "brakecheck":
            if not self._braking and self.rng.random() < 0.3 * i:
                self._brake_lead(env, i)
        elif self.rng.random() < 0.2 * i:
            self._cut_in(env)

    def _ahead(self, env: Any) -> list[tuple[float, float, Any]]:
        """(longitudinal, lateral, vehicle) of the other vehicles, relative to the ego's lane
        frame."""
        ego = env.vehicle
        lane = env.road.network.get_lane(ego.lane_index)
        s0, y0 = lane.local_coordinates(ego.position)
        out = []
        for v in env.road.vehicles:
            if v is not ego:
                s, y = lane.local_coordinates(v.position)
                out.append((s - s0, y - y0, v))
        return out

    def _brake_lead(self, env: Any, i: float) -> None:
        lead = [(ds, v) for ds, dy, v in self._ahead(env) if 0 < ds < 60 and abs(dy) < 2.0]
        if not lead:
            return
        _, vehicle = min(lead, key=lambda t: t[0])
        if not hasattr(vehicle, "target_speed"):
            return
        steps = int(self.rng.integers(8, 16))  # 1.6-3.2 s of hard braking at 5 Hz
        self._braking[id(vehicle)] = (vehicle, float(vehicle.target_speed), steps)
        vehicle.target_speed = max(1.0, float(vehicle.speed) * (1.0 - 0.8 * i))

    def _release(self, env: Any) -> None:
        for key, (vehicle, speed, left) in list(self._braking.items()):
            if left <= 1:
                vehicle.target_speed = speed
                del self._braking[key]
            else:
                self._braking[key] = (vehicle, speed, left - 1)

    def _cut_in(self, env: Any) -> None:
        ego = env.vehicle
        near = [(ds, v) for ds, dy, v in self._ahead(env) if 4 < ds < 25 and 2.0 <= abs(dy) < 6.0]
        if not near or not hasattr(near[0][1], "target_lane_index"):
            return
        _, vehicle = min(near, key=lambda t: t[0])
        vehicle.target_lane_index = ego.lane_index
        vehicle.timer = 0.0  # MOBIL decides again only after its lane-change delay
