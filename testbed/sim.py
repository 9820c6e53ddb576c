"""CarRacing-v3 adapter: headless, seeded tracks, privileged vehicle state, safe restarts.

The adapter keeps CarRacing's native physics (50 fps) and picture. Rendering is the cost of a
step; :class:`FastCarRacing` draws exactly the same frame but skips, before transforming them,
the road and grass polygons that lie far outside the camera's view.

>>> sim = CarRacingSim(seed=3)
>>> frame = sim.reset()
>>> frame.shape, sim.state().wheels_on_road
((96, 96, 3), 4)
>>> sim.close()
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

#: Half-width of the CarRacing road in metres (``TRACK_WIDTH = 40 / SCALE``).
ROAD_HALF_WIDTH = 40 / 6
#: Frames of CarRacing's zoom-in animation at the start of an episode (its first second).
ZOOM_FRAMES = 50
#: Rows at the bottom of the 96×96 frame occupied by the indicator bar.
INDICATOR_ROWS = 12
#: Native control rate of CarRacing.
FPS = 50

# A polygon that reaches into the 1000×800 window (about 62×49 units at CarRacing's zoom, car at a
# quarter height) has its centroid within 48 + 12 units of the car; farther ones change no pixel.
_CULL_RADIUS = 64.0


def _fast_env_class() -> type:
    from gymnasium.envs.box2d import car_racing as cr

    class FastCarRacing(cr.CarRacing):
        """CarRacing with view culling of road and grass polygons (identical pixels)."""

        def _render_road(self, zoom: float, translation: Any, angle: float) -> None:
            bounds = cr.PLAYFIELD
            field = [(bounds, bounds), (bounds, -bounds), (-bounds, -bounds), (-bounds, bounds)]
            self._draw_colored_polygon(
                self.surf, field, self.bg_color, zoom, translation, angle, clip=False
            )
            cx, cy = self.car.hull.position
            radius = _CULL_RADIUS if self.t >= 1.0 else 1e9  # zooming out: draw everything
            if getattr(self, "_dg_grass", None) is None:
                g = cr.GRASS_DIM
                xs, ys = np.meshgrid(np.arange(-20, 20, 2), np.arange(-20, 20, 2), indexing="ij")
                self._dg_grass = np.stack([xs.ravel() * g, ys.ravel() * g], axis=1)
            gx, gy = self._dg_grass[:, 0], self._dg_grass[:, 1]
            g = cr.GRASS_DIM
            near = np.hypot(gx + g / 2 - cx, gy + g / 2 - cy) < radius
            for x0, y0 in self._dg_grass[near]:
                poly = [(x0 + g, y0), (x0, y0), (x0, y0 + g), (x0 + g, y0 + g)]
                self._draw_colored_polygon(
                    self.surf, poly, self.grass_color, zoom, translation, angle
                )
            if getattr(self, "_dg_road_n", -1) != len(self.road_poly):
                self._dg_road_n = len(self.road_poly)
                self._dg_road_c = np.array(
                    [np.mean(np.asarray(p, dtype=float), axis=0) for p, _ in self.road_poly]
                ).reshape(-1, 2)
            c = self._dg_road_c
            near_road = np.flatnonzero(np.hypot(c[:, 0] - cx, c[:, 1] - cy) < radius)
            for i in near_road:
                poly, color = self.road_poly[i]
                poly = [(p[0], p[1]) for p in poly]
                color = [int(v) for v in color]
                self._draw_colored_polygon(self.surf, poly, color, zoom, translation, angle)

        def reset(self, *, seed: int | None = None, options: dict | None = None):  # type: ignore[override]
            self._dg_road_n = -1
            return super().reset(seed=seed, options=options)

    return FastCarRacing


def make_env(fast: bool = True, **kwargs: Any) -> Any:
    """A headless CarRacing-v3 environment (continuous actions, ``state_pixels`` frames).

    ``fast=True`` uses the culling renderer (same pixels); ``fast=False`` the stock class.

    >>> env = make_env()
    >>> env.reset(seed=1)[0].shape
    (96, 96, 3)
    >>> env.close()
    """
    if fast:
        return _fast_env_class()(**kwargs)
    from gymnasium.envs.box2d.car_racing import CarRacing

    return CarRacing(**kwargs)


def car_speed(env: Any) -> float:
    """Speed (m/s) of a CarRacing car, read from ``env.unwrapped.car`` through any wrappers;
    NaN before the first reset (no car yet).

    >>> env = make_env()
    >>> math.isnan(car_speed(env))
    True
    >>> _ = env.reset(seed=1)
    >>> car_speed(env)
    0.0
    >>> env.close()
    """
    car = getattr(getattr(env, "unwrapped", env), "car", None)
    if car is None:
        return math.nan
    vx, vy = car.hull.linearVelocity
    return math.hypot(float(vx), float(vy))


@dataclass(frozen=True)
class VehicleState:
    """Privileged vehicle state read from the Box2D world.

    ``heading`` is the direction of travel in radians (world frame, ``atan2``); ``cte`` the
    signed cross-track error to the centreline in metres (positive: left of the centreline);
    ``progress`` the index of the nearest centreline point; ``wheels_on_road`` 0..4.
    """

    x: float
    y: float
    heading: float
    speed: float
    cte: float
    heading_error: float
    progress: int
    wheels_on_road: int

    @property
    def wheels_off_road(self) -> int:
        """Number of wheels not touching a road tile."""
        return 4 - self.wheels_on_road


class Track:
    """The centreline of a CarRacing track as numpy arrays, with geometry queries.

    >>> import math
    >>> t = Track(np.array([[0, 0, 0, 0], [0, 0, 0, 10], [0, 0, 10, 10], [0, 0, 10, 0]]))
    >>> round(t.cross_track(5.0, 1.0)[0], 6)   # 1 m inside the first segment (x=0 → y up)
    -1.0
    """

    def __init__(self, points: Any) -> None:
        pts = np.asarray(points, dtype=float)
        self.xy = pts[:, 2:4].copy()
        self.n = len(self.xy)
        nxt = np.roll(self.xy, -1, axis=0)
        self.seg = nxt - self.xy
        self.seg_len = np.maximum(np.hypot(self.seg[:, 0], self.seg[:, 1]), 1e-9)
        self.tangent = self.seg / self.seg_len[:, None]
        self.direction = np.arctan2(self.tangent[:, 1], self.tangent[:, 0])
        self.length = float(self.seg_len.sum())

    def cross_track(self, x: float, y: float) -> tuple[float, int, float]:
        """(signed cte, nearest segment index, along-segment fraction) of point (x, y)."""
        d = np.array([x, y]) - self.xy
        t = np.clip((d * self.tangent).sum(1) / self.seg_len, 0.0, 1.0)
        proj = self.xy + self.seg * t[:, None]
        dist = np.hypot(x - proj[:, 0], y - proj[:, 1])
        i = int(np.argmin(dist))
        cross = self.tangent[i, 0] * d[i, 1] - self.tangent[i, 1] * d[i, 0]
        return float(math.copysign(dist[i], cross) if dist[i] > 0 else 0.0), i, float(t[i])

    def point_ahead(self, index: int, frac: float, distance: float) -> np.ndarray:
        """The centreline point ``distance`` metres ahead of (segment ``index``, ``frac``)."""
        remaining = distance + frac * self.seg_len[index]
        i = index
        for _ in range(self.n):
            if remaining <= self.seg_len[i]:
                return self.xy[i] + self.tangent[i] * remaining
            remaining -= self.seg_len[i]
            i = (i + 1) % self.n
        return self.xy[i]

    def curvature_ahead(self, index: int, segments: int) -> float:
        """Largest absolute heading change (rad) over the next ``segments`` segments."""
        idx = (index + np.arange(segments + 1)) % self.n
        dirs = np.unwrap(self.direction[idx])
        return float(np.max(np.abs(dirs - dirs[0])))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class CarRacingSim:
    """A seeded CarRacing track with state queries, lap counting and safe restarts.

    ``step`` ignores CarRacing's own termination (lap finished, out of playfield): the
    testbed's requirement checks decide when something went wrong and :meth:`restart` puts the
    car back.

    >>> sim = CarRacingSim(seed=0)
    >>> _ = sim.reset()
    >>> for _ in range(5):
    ...     frame = sim.step(np.array([0.0, 0.5, 0.0]))
    >>> sim.frame_id, sim.lap
    (5, 0)
    >>> sim.close()
    """

    def __init__(self, seed: int = 0, fast: bool = True) -> None:
        self.seed = int(seed)
        self.env = make_env(fast=fast)
        self.track: Track | None = None
        self.frame_id = 0
        self.restarts = 0
        self._progress_total = 0
        self._last_index = 0
        self._last_state: VehicleState | None = None

    @property
    def unwrapped(self) -> Any:
        """The CarRacing instance (Box2D world, car, track)."""
        return self.env

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Build the track of ``seed`` (default: the constructor's) and return the first frame."""
        if seed is not None:
            self.seed = int(seed)
        obs, _ = self.env.reset(seed=self.seed)
        self.track = Track(self.env.track)
        self.frame_id = 0
        self.restarts = 0
        self._progress_total = 0
        self._last_index = 0
        self._last_state = None
        return obs

    def step(self, action: Any) -> np.ndarray:
        """Apply ``action`` = (steer, gas, brake) for one 1/50 s step and return the frame."""
        a = np.asarray(action, dtype=np.float64)
        obs, _, _, _, _ = self.env.step(a)
        self.frame_id += 1
        self._last_state = None
        return obs

    @property
    def lap(self) -> int:
        """Completed laps since reset (forward progress along the centreline)."""
        self.state()
        return max(0, self._progress_total // max(self.track.n, 1)) if self.track else 0

    def state(self) -> VehicleState:
        """Vehicle state now (cached per step)."""
        if self._last_state is not None:
            return self._last_state
        car = self.env.car
        x, y = (float(v) for v in car.hull.position)
        vx, vy = (float(v) for v in car.hull.linearVelocity)
        heading = _wrap(car.hull.angle + math.pi / 2)  # Box2D forward is the body's +y axis
        cte, index, _ = self.track.cross_track(x, y)
        delta = (index - self._last_index + self.track.n // 2) % self.track.n - self.track.n // 2
        self._progress_total += delta
        self._last_index = index
        on_road = sum(1 for w in car.wheels if len(w.tiles) > 0)
        self._last_state = VehicleState(
            x=x,
            y=y,
            heading=heading,
            speed=math.hypot(vx, vy),
            cte=cte,
            heading_error=_wrap(heading - float(self.track.direction[index])),
            progress=index,
            wheels_on_road=on_road,
        )
        return self._last_state

    def nearest(self) -> tuple[int, float]:
        """(segment index, fraction) of the car's projection on the centreline."""
        x, y = (float(v) for v in self.env.car.hull.position)
        _, i, t = self.track.cross_track(x, y)
        return i, t

    def restart(self, back: int = 2) -> np.ndarray:
        """Put the car, at rest, on the centreline ``back`` points behind its nearest point.

        Like SelfOracle's simulator after a crash, so that a run goes on. Returns a fresh frame
        (one physics step with a zero action; the frame counter advances by one).
        """
        from gymnasium.envs.box2d.car_dynamics import Car

        self.state()
        i = (self._last_index - back) % self.track.n
        alpha, beta, x, y = self.env.track[i]
        self.env.car.destroy()
        self.env.car = Car(self.env.world, beta, x, y)
        self._last_index = i
        self.restarts += 1
        return self.step(np.zeros(3))

    def close(self) -> None:
        """Release the pygame/Box2D resources."""
        self.env.close()
