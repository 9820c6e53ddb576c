"""Expert driver with privileged state: pure pursuit on the centreline plus speed control.

It produces the nominal training data (with injected, then corrected, steering noise so the
data covers recoveries) and plays the human who takes over after a hand-over.

>>> from deepguard.testbed.sim import CarRacingSim
>>> sim = CarRacingSim(seed=5); _ = sim.reset()
>>> expert = Expert()
>>> for _ in range(200):
...     _ = sim.step(expert.act(sim))
>>> abs(sim.state().cte) < 2.0
True
>>> sim.close()
"""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .control import speed_command

if TYPE_CHECKING:
    from .sim import CarRacingSim


class ExpertConfig(BaseModel):
    """Parameters of the pure-pursuit expert (speeds in m/s, distances in metres)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    lookahead: float = Field(3.0, gt=0)
    lookahead_per_speed: float = Field(0.15, ge=0)
    steer_gain: float = Field(3.0, gt=0)
    v_max: float = Field(22.0, gt=0)
    v_min: float = Field(12.0, gt=0)
    curve_window: int = Field(12, ge=1, description="segments looked ahead for slow-down")
    curve_full: float = Field(1.0, gt=0, description="heading change (rad) that means v_min")


class Expert:
    """Pure-pursuit driver. ``act(sim)`` returns ``np.array([steer, gas, brake])``."""

    def __init__(self, config: ExpertConfig | None = None) -> None:
        self.config = config or ExpertConfig()

    def reset(self) -> None:
        """Nothing to forget (the expert is memoryless)."""

    def target_speed(self, sim: CarRacingSim) -> float:
        """Speed target from the track curvature ahead."""
        c = self.config
        i, _ = sim.nearest()
        curve = sim.track.curvature_ahead(i, c.curve_window)
        return c.v_max - (c.v_max - c.v_min) * min(1.0, curve / c.curve_full)

    def act(self, sim: CarRacingSim) -> np.ndarray:
        """The expert command for the current state of ``sim``."""
        c = self.config
        st = sim.state()
        i, t = sim.nearest()
        target = sim.track.point_ahead(i, t, c.lookahead + c.lookahead_per_speed * st.speed)
        bearing = math.atan2(target[1] - st.y, target[0] - st.x)
        alpha = (bearing - st.heading + math.pi) % (2 * math.pi) - math.pi
        steer = float(np.clip(-c.steer_gain * alpha, -1.0, 1.0))
        gas, brake = speed_command(st.speed, self.target_speed(sim))
        return np.array([steer, gas, brake], dtype=np.float64)


class TakeoverHuman:
    """The human who takes over after a hand-over: the expert, but while the car is off the
    lane centre or not aligned with it (|cte| above ``aligned_cte`` m or |heading error| above
    ``aligned_heading`` rad) it holds at most ``recovery_speed`` m/s, as a driver does who
    takes over a car stopped askew in the lane: back to the centre at a crawl first (3 m/s,
    11 km/h), then up to speed. The plain expert accelerates at once along a wide arc, and a
    car stopped at 1.8 m with 0.5 rad of heading error then leaves the lane under the human's
    hands; at a crawl the car still swings out about 0.6 m before it points back (CarRacing's
    car has a large turning circle and no reverse).

    >>> from deepguard.testbed.sim import CarRacingSim
    >>> sim = CarRacingSim(seed=5); _ = sim.reset()
    >>> human = TakeoverHuman()
    >>> for _ in range(200):
    ...     _ = sim.step(human.act(sim))
    >>> abs(sim.state().cte) < 2.0
    True
    >>> sim.close()
    """

    def __init__(
        self,
        expert: Expert | None = None,
        recovery_speed: float = 3.0,
        aligned_cte: float = 0.75,
        aligned_heading: float = 0.2,
    ) -> None:
        self.expert = expert or Expert()
        self.recovery_speed = float(recovery_speed)
        self.aligned_cte = float(aligned_cte)
        self.aligned_heading = float(aligned_heading)

    def reset(self) -> None:
        """Nothing to forget (the expert is memoryless)."""

    def act(self, sim: CarRacingSim) -> np.ndarray:
        """The human's command for the current state of ``sim``."""
        command = self.expert.act(sim)
        st = sim.state()
        if abs(st.cte) > self.aligned_cte or abs(st.heading_error) > self.aligned_heading:
            target = min(self.recovery_speed, self.expert.target_speed(sim))
            command[1], command[2] = speed_command(st.speed, target)
        return command


class DelayedHuman:
    """The expert as the human after a hand-over: it reacts ``delay`` steps late.

    Its commands lag the expert's by ``delay`` steps (a reaction-time model); before it has
    seen ``delay`` steps it outputs a coasting command.

    >>> h = DelayedHuman(delay=3)
    >>> h.delay
    3
    """

    def __init__(self, delay: int = 25, expert: Expert | None = None) -> None:
        self.delay = int(delay)
        self.expert = expert or Expert()
        self._queue: deque[np.ndarray] = deque()

    def reset(self) -> None:
        """Forget pending commands (call when the human takes over)."""
        self._queue.clear()

    def act(self, sim: CarRacingSim) -> np.ndarray:
        """The command the human applies now."""
        self._queue.append(self.expert.act(sim))
        if len(self._queue) <= self.delay:
            return np.array([0.0, 0.0, 0.0])
        return self._queue.popleft()


class SteeringNoise:
    """Ornstein-Uhlenbeck steering perturbation that switches on and off (seeded).

    Used while recording: the *executed* command is the expert's plus this noise, the *label*
    is the expert's clean command, so the data shows how to recover from a drift.

    >>> n = SteeringNoise(seed=1)
    >>> len({round(n.sample(), 6) for _ in range(400)}) > 1  # switched on for some stretches
    True
    """

    def __init__(
        self, seed: int = 0, sigma: float = 0.35, theta: float = 0.15, duty: float = 0.4
    ) -> None:
        self.rng = np.random.default_rng(seed)
        self.sigma, self.theta, self.duty = sigma, theta, duty
        self.value = 0.0
        self.on = False
        self._left = 0

    def sample(self) -> float:
        """Noise to add to the steering this step."""
        if self._left <= 0:
            self.on = bool(self.rng.random() < self.duty)
            self._left = int(self.rng.integers(20, 80))
        self._left -= 1
        self.value += -self.theta * self.value + self.sigma * math.sqrt(self.theta) * float(
            self.rng.standard_normal()
        )
        return self.value if self.on else 0.0
