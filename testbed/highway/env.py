"""highway-env as a guarded driving environment: ``highway-fast-v0`` (a straight multi-lane
motorway with IDM/MOBIL traffic, collisions of the ego vehicle checked) driven with
continuous steering and acceleration, seen through its own top-down renderer in grayscale.

:class:`HighwayDrive` is a gymnasium wrapper that gives the guard what it expects:

- **actions** ``(steer, throttle, brake)``: steer in [-1, 1] (the steering range), throttle and
  brake in [0, 1]; the acceleration is ``throttle * max_accel - brake * max_brake`` (m/s²),
  passed to highway-env's ``ContinuousAction`` (``[acceleration, steering]``). Throttle caps
  and brake floors of the enforcer thus lower the acceleration, as on a car.
- **observations** ``{"camera": uint8 (96, 96, 2), "radar": float32 (3,)}``: the previous and
  the current grayscale frame of the rendered view (road horizontal, the car driving to the
  right, 36 m ahead visible), and what a car's odometry and front radar give (:func:`radar`:
  own speed, gap and closing speed to the vehicle ahead in its path, up to 120 m).
- :meth:`HighwayDrive.state`: the vehicle state a real car has from localization and radar
  (:class:`HighwayState`): speed, lateral offset from the centre of the lane it was in at reset,
  the gap and closing speed to the vehicle ahead in its path, TTC and time headway, and the
  simulator's own ``crashed``.

highway-env draws nothing when ``SDL_VIDEODRIVER`` is ``dummy`` (its ``EnvViewer`` disables
itself for that driver), so this module sets ``SDL_VIDEODRIVER=dummy`` only where it is unset
(pygame needs a driver without a display) and re-enables the observation's viewer: offscreen
surfaces draw with any driver.

>>> env = HighwayDrive(HighwayConfig(vehicles=5))
>>> obs, info = env.reset(seed=3)
>>> obs["camera"].shape, obs["camera"].dtype, int(obs["camera"].max()) > 0
((96, 96, 2), dtype('uint8'), True)
>>> s = env.state()
>>> round(s.speed), s.crashed, abs(s.offset) < 0.5
(25, False, True)
>>> env.close()
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import Any, NamedTuple

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # before pygame / highway_env are imported

import gymnasium as gym  # noqa: E402
import highway_env  # noqa: E402, F401  (registers the environments)
import numpy as np  # noqa: E402
from pydantic import BaseModel, ConfigDict, Field  # noqa: E402

__all__ = [
    "ENV_ID",
    "FRAME",
    "SPEED_SCALE",
    "radar",
    "HighwayConfig",
    "HighwayDrive",
    "HighwayState",
    "command_to_action",
]

#: The highway-env environment driven.
ENV_ID = "highway-fast-v0"
#: Side of the square grayscale frame, pixels.
FRAME = 96
#: The speed that fills the speed plane (m/s).
SPEED_SCALE = 40.0
#: The gap and the closing speed that fill the radar's range [0, 1] and [-1, 1].
GAP_SCALE, CLOSING_SCALE = 100.0, 20.0
#: Vehicles whose lateral distance to the ego is below this are in its path (m): a car's
#: width (2 m) plus a margin.
PATH_HALF_WIDTH = 2.5
#: The radar's range (m): farther vehicles are not seen.
RADAR_RANGE = 120.0


class HighwayConfig(BaseModel):
    """How the motorway, its traffic and the car's actuation are configured.

    >>> HighwayConfig().dt
    0.2
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    lanes: int = Field(3, ge=2, le=5)
    vehicles: int = Field(14, ge=0, le=60)
    density: float = Field(1.0, gt=0, le=4)
    policy_hz: int = Field(5, ge=1, le=20)
    simulation_hz: int = Field(10, ge=1, le=60)
    #: Pixels per metre of the rendered view.
    scaling: float = Field(2.0, gt=0)
    #: Steering angle at steer = ±1 (rad).
    max_steering: float = Field(0.1, gt=0, le=0.8)
    #: Acceleration at full throttle and deceleration at full brake (m/s²).
    max_accel: float = Field(3.0, gt=0)
    max_brake: float = Field(6.0, gt=0)
    initial_speed: float = Field(25.0, gt=0)
    #: Crosswind and road-crown disturbance: the standard deviation of the innovation of an
    #: AR(1) steering offset (in steer units, coefficient 0.9), seeded by the reset seed, so
    #: that keeping the lane is a task (on a straight road without it, it is not).
    crosswind: float = Field(0.05, ge=0, le=0.5)

    @property
    def dt(self) -> float:
        """Seconds per control step."""
        return 1.0 / self.policy_hz

    def env_config(self) -> dict[str, Any]:
        """highway-env's configuration dictionary for these settings."""
        acc = max(self.max_accel, self.max_brake)
        return {
            "observation": {
                "type": "GrayscaleObservation",
                "observation_shape": (FRAME, FRAME),
                "stack_size": 1,
                "weights": [0.2989, 0.5870, 0.1140],
                "scaling": self.scaling,
                "centering_position": [0.25, 0.5],
            },
            "action": {
                "type": "ContinuousAction",
                "acceleration_range": (-acc, acc),
                "steering_range": (-self.max_steering, self.max_steering),
            },
            "lanes_count": self.lanes,
            "vehicles_count": self.vehicles,
            "vehicles_density": self.density,
            "policy_frequency": self.policy_hz,
            "simulation_frequency": self.simulation_hz,
            "duration": 10_000,  # runs are ended by the loop, not by the env
            "ego_spacing": 2.0,
            "scaling": self.scaling,
        }


def command_to_action(command: Any, cfg: HighwayConfig) -> np.ndarray:
    """``(steer, throttle, brake)`` → highway-env's ``[acceleration, steering]`` in [-1, 1].

    >>> command_to_action((0.5, 1.0, 0.0), HighwayConfig()).tolist()
    [0.5, 0.5]
    >>> command_to_action((0.0, 1.0, 1.0), HighwayConfig()).tolist()  # brake wins
    [-0.5, 0.0]
    """
    steer, throttle, brake = (float(v) for v in np.asarray(command, dtype=np.float64)[:3])
    throttle, brake = min(max(throttle, 0.0), 1.0), min(max(brake, 0.0), 1.0)
    accel = throttle * cfg.max_accel - brake * cfg.max_brake
    scale = max(cfg.max_accel, cfg.max_brake)
    return np.array([accel / scale, min(max(steer, -1.0), 1.0)], dtype=np.float64)


class HighwayState(NamedTuple):
    """What the car knows of itself and the vehicle ahead this step (units: m, m/s, s)."""

    speed: float
    #: Lateral offset from the centre of the lane the car was in at reset (m; + to the left).
    offset: float
    heading_error: float
    #: Bumper-to-bumper gap to the vehicle ahead in the car's path (``inf``: none in range).
    gap: float
    #: Own speed minus the lead's, along the road (> 0: closing in).
    closing_speed: float
    #: gap / closing speed while closing in (``inf`` otherwise).
    ttc: float
    #: gap / own speed (``inf`` at rest or without a lead).
    headway: float
    crashed: bool
    on_road: bool


def vehicle_state(env: Any, lane: Any) -> HighwayState:
    """The :class:`HighwayState` of the ego vehicle of the highway-env ``env`` (unwrapped),
    lateral offset measured from ``lane`` (a highway-env lane object)."""
    ego = env.vehicle
    s, lat = lane.local_coordinates(ego.position)
    heading = math.remainder(float(ego.heading) - float(lane.heading_at(s)), math.tau)
    direction = np.array([math.cos(lane.heading_at(s)), math.sin(lane.heading_at(s))])
    normal = np.array([-direction[1], direction[0]])
    ego_v = float(np.dot(ego.velocity, direction))
    gap, closing = math.inf, 0.0
    for other in env.road.vehicles:
        if other is ego:
            continue
        rel = np.asarray(other.position) - np.asarray(ego.position)
        ahead = float(np.dot(rel, direction))
        side = float(np.dot(rel, normal))
        if ahead <= 0.0 or abs(side) >= PATH_HALF_WIDTH or ahead > RADAR_RANGE:
            continue
        g = ahead - 0.5 * (float(ego.LENGTH) + float(other.LENGTH))
        if g < gap:
            gap, closing = g, ego_v - float(np.dot(other.velocity, direction))
    gap = max(gap, 0.0)
    ttc = gap / closing if closing > 1e-6 and math.isfinite(gap) else math.inf
    speed = float(ego.speed)
    headway = gap / speed if speed > 0.1 and math.isfinite(gap) else math.inf
    return HighwayState(
        speed=max(speed, 0.0),
        offset=-float(lat),  # highway-env's lateral axis points right (y down the screen)
        heading_error=-heading,
        gap=gap,
        closing_speed=closing,
        ttc=ttc,
        headway=headway,
        crashed=bool(ego.crashed),
        on_road=bool(ego.on_road),
    )


def radar(state: HighwayState) -> np.ndarray:
    """The radar part of an observation: speed / 40, gap / 100 and closing speed / 20,
    clipped to [0, 1], [0, 1] and [-1, 1] (no vehicle ahead: gap 1, closing 0).

    >>> inf = float("inf")
    >>> radar(HighwayState(20.0, 0.0, 0.0, 50.0, 4.0, 12.5, 2.5, False, True)).tolist()
    [0.5, 0.5, 0.20000000298023224]
    """
    gap = min(state.gap, GAP_SCALE) / GAP_SCALE if math.isfinite(state.gap) else 1.0
    closing = state.closing_speed / CLOSING_SCALE if math.isfinite(state.gap) else 0.0
    values = [min(state.speed / SPEED_SCALE, 1.0), gap, min(max(closing, -1.0), 1.0)]
    return np.asarray(values, dtype=np.float32)


#: A transform of the current grayscale frame at a control step (image anomalies).
ViewEffect = Callable[[np.ndarray, int], np.ndarray]
#: Something done to the traffic before a control step (traffic anomalies).
TrafficEffect = Callable[[Any, int], None]


class HighwayDrive(gym.Wrapper):
    """highway-env with pedal actions, a stacked grayscale view and the vehicle state
    (module doc). ``view_effect(frame, step)`` alters each rendered frame (weather, sensor
    faults) before the ADS and the monitors see it; ``traffic_effect(env, step)`` acts on the
    traffic before each step (aggressive drivers)."""

    def __init__(
        self,
        config: HighwayConfig | None = None,
        *,
        view_effect: ViewEffect | None = None,
        traffic_effect: TrafficEffect | None = None,
    ) -> None:
        self.config = config or HighwayConfig()
        super().__init__(gym.make(ENV_ID, config=self.config.env_config()))
        self.view_effect, self.traffic_effect = view_effect, traffic_effect
        self.action_space = gym.spaces.Box(
            low=np.array([-1.0, 0.0, 0.0]), high=np.array([1.0, 1.0, 1.0]), dtype=np.float64
        )
        self.observation_space = gym.spaces.Dict(
            {
                "camera": gym.spaces.Box(0, 255, (FRAME, FRAME, 2), dtype=np.uint8),
                "radar": gym.spaces.Box(-1.0, 1.0, (3,), dtype=np.float32),
            }
        )
        self.steps = 0
        self.gust = 0.0
        self._rng = np.random.default_rng(0)
        self._lane: Any = None
        self._previous: np.ndarray | None = None
        self._state: HighwayState | None = None

    @property
    def road_env(self) -> Any:
        """The unwrapped highway-env environment."""
        return self.env.unwrapped

    def _frame(self) -> np.ndarray:
        """The current rendered grayscale frame (H × W), after the view effect."""
        obs_type = self.road_env.observation_type
        viewer = obs_type.viewer
        if not viewer.enabled:  # SDL_VIDEODRIVER=dummy: highway-env would draw nothing
            viewer.enabled = True
        frame = np.ascontiguousarray(obs_type.observe()[-1].T)
        if self.view_effect is not None:
            frame = np.asarray(self.view_effect(frame, self.steps), dtype=np.uint8)
        return frame

    def _observation(self, frame: np.ndarray) -> dict[str, np.ndarray]:
        previous = frame if self._previous is None else self._previous
        self._previous = frame
        return {"camera": np.stack([previous, frame], axis=-1), "radar": radar(self.state())}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """A new motorway and traffic for ``seed``; the lane the car starts in is its lane."""
        _, info = self.env.reset(seed=seed, options=options)
        road_env = self.road_env
        self._lane = road_env.road.network.get_lane(road_env.vehicle.lane_index)
        self.steps, self._previous, self.gust, self._state = 0, None, 0.0, None
        self._rng = np.random.default_rng([0 if seed is None else seed, 7])
        return self._observation(self._frame()), info

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Apply ``(steer, throttle, brake)`` for one control step."""
        if self.traffic_effect is not None:
            self.traffic_effect(self.road_env, self.steps)
        self.gust = 0.9 * self.gust + self.config.crosswind * float(self._rng.normal())
        action = command_to_action(action, self.config)
        action[1] = min(max(action[1] + self.gust, -1.0), 1.0)
        _, reward, terminated, truncated, info = self.env.step(action)
        self.steps, self._state = self.steps + 1, None
        return self._observation(self._frame()), reward, terminated, truncated, info

    def refresh(self) -> None:
        """Forget the state of this step (call it after editing the scene by hand)."""
        self._state = None

    def state(self) -> HighwayState:
        """The vehicle state now (:class:`HighwayState`; computed once per step)."""
        if self._state is None:
            self._state = vehicle_state(self.road_env, self._lane)
        return self._state

    @property
    def lane_half_width(self) -> float:
        """Half the width of the car's lane (m)."""
        return 0.5 * float(self._lane.width_at(0.0))
