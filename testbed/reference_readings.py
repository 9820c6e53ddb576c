"""The map readings of the testbed: what the ``reference`` and ``risk`` signals read.

A :class:`~deepguard.monitors.reference.MapReading` is the step's vehicle reading plus the
localization pose and the lane-level map's centreline ahead. The testbed's map is the
track's centreline polyline (:class:`~.sim.Track`), its localization the simulator's pose.

- **In the loop**: :func:`map_reading` builds it from the track and the state the frame was
  taken in, with the command just issued (the loop calls it for a guard that reads a
  :data:`MAP_SIGNALS` signal).
- **Offline**: a run log has no pose, so :func:`map_readings_of` *replays* the run: the logged
  applied commands stepped again on the same track (with its restarts), which gives the
  states the guard saw to within 0.1 mm of cte (Box2D is deterministic; the log keeps six
  significant digits). The replay renders no frame: ~1 s per 700 steps here.

>>> from deepguard.testbed.sim import FPS as SIM_FPS, ROAD_HALF_WIDTH as HALF, CarRacingSim
>>> (FPS, ROAD_HALF_WIDTH) == (SIM_FPS, HALF)
True
>>> sim = CarRacingSim(seed=3); _ = sim.reset()
>>> r = map_reading(sim.track, sim.state(), 0.1)
>>> r.path.shape[1], round(float(np.hypot(*(r.path[0] - (r.x, r.y)))), 3) == round(abs(r.cte), 3)
(2, True)
>>> sim.close()
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from deepguard.monitors.reference import MapReading

from .errors import TestbedError

if TYPE_CHECKING:
    from .sim import Track

#: The testbed's step (1/50 s) and lane half width (m): :mod:`.sim`'s, without importing it.
FPS, ROAD_HALF_WIDTH = 50, 40 / 6

#: The testbed signals that read a :class:`MapReading` (pose and map), not only the state.
MAP_SIGNALS = frozenset({"reference", "risk"})

#: Metres of centreline ahead a map reading carries (more than any lookahead at top speed).
PATH_AHEAD = 30.0


def needs_map(signals: Sequence[str]) -> bool:
    """Whether some of ``signals`` (a guard's reading signals) read the map.

    >>> needs_map(("cte", "reference")), needs_map(("cte",))
    (True, False)
    """
    return any(s in MAP_SIGNALS for s in signals)


def path_ahead(
    track: Track, x: float, y: float, index: int, ahead: float = PATH_AHEAD
) -> np.ndarray:
    """The centreline from the projection of (x, y) on segment ``index`` onwards, at least
    ``ahead`` metres of it: the projection, then the track's points.

    >>> from deepguard.testbed.sim import Track
    >>> t = Track(np.array([[0, 0, 0, 0], [0, 0, 10, 0], [0, 0, 10, 10], [0, 0, 0, 10]]))
    >>> path_ahead(t, 4.0, 1.0, 0, ahead=12.0).tolist()
    [[4.0, 0.0], [10.0, 0.0], [10.0, 10.0]]
    """
    i = int(index) % track.n
    p = np.array([x, y]) - track.xy[i]
    t = min(max(float(p @ track.tangent[i]) / track.seg_len[i], 0.0), 1.0)
    points = [track.xy[i] + track.seg[i] * t]
    covered = (1.0 - t) * track.seg_len[i]
    j = (i + 1) % track.n
    points.append(track.xy[j])
    for _ in range(track.n):
        if covered >= ahead:
            break
        covered += track.seg_len[j]
        j = (j + 1) % track.n
        points.append(track.xy[j])
    return np.asarray(points, dtype=np.float64)


def map_reading(track: Track, state: Any, steering: float) -> MapReading:
    """The map reading of ``state`` (a :class:`~.sim.VehicleState`: the pose, speed, cte,
    heading error and nearest segment ``progress``) on ``track`` with the issued
    ``steering``."""
    return MapReading(
        cte=float(state.cte),
        heading_error=float(state.heading_error),
        speed=float(state.speed),
        steering=float(steering),
        dt=1.0 / FPS,
        lane_half_width=ROAD_HALF_WIDTH,
        x=float(state.x),
        y=float(state.y),
        heading=float(state.heading),
        path=path_ahead(track, state.x, state.y, state.progress),
    )


def _track_of(log: Mapping[str, np.ndarray]) -> int:
    tracks = np.asarray(log.get("track", ()))
    if not len(tracks):
        raise TestbedError("a run log without its track column cannot be replayed on the map")
    return int(tracks[0])


def replay_states(log: Mapping[str, np.ndarray], restart_back: int = 2) -> tuple[list[Any], Track]:
    """The states the guard saw at each step of a recorded run: the run's applied commands
    (``edited_*``: the ADS's in an unguarded run) stepped again on its track after the
    zoom-in, restarted where the log restarted (``restart_back``: the run's
    ``DriveConfig.restart_back``), and the track."""
    commands = np.stack(
        [
            np.asarray(log[c], dtype=np.float64)
            for c in ("edited_steering", "edited_throttle", "edited_brake")
        ],
        axis=1,
    )
    from .sim import ZOOM_FRAMES, CarRacingSim

    restart = np.asarray(log.get("restart", np.zeros(len(commands))), dtype=bool)
    sim = CarRacingSim(seed=_track_of(log))
    try:
        sim.reset()
        sim.env._render = _physics_only  # no frames: Box2D's state never depends on them
        for _ in range(ZOOM_FRAMES):
            sim.step(np.zeros(3))
        states = []
        for i, command in enumerate(commands):
            states.append(sim.state())
            sim.step(command)
            if restart[i]:
                sim.restart(back=restart_back)
        track = sim.track
    finally:
        sim.close()
    return states, track


def _physics_only(*_: Any, **__: Any) -> None:
    """CarRacing's renderer, replaced in a replay: 30x faster, the same states."""
    return None


def _digest(log: Mapping[str, np.ndarray]) -> str:
    h = hashlib.sha256(str(_track_of(log)).encode())
    for column in ("edited_steering", "edited_throttle", "edited_brake", "restart", "steering"):
        h.update(np.ascontiguousarray(np.asarray(log[column], dtype=np.float64)).tobytes())
    return h.hexdigest()


#: Replayed runs by :func:`_digest` (the most recent :data:`_CACHED` runs).
_REPLAYED: dict[str, tuple[MapReading, ...]] = {}
_CACHED = 256


def map_readings_of(log: Mapping[str, np.ndarray]) -> list[MapReading]:
    """The map readings a guard saw along a recorded run (:func:`replay_states`, with the
    command the ADS issued at each step); replays are cached by the log's content.

    >>> log = {"track": np.array([3, 3]), "steering": np.array([0.0, 0.1]),
    ...        "edited_steering": np.array([0.0, 0.1]), "edited_throttle": np.array([0.5, 0.5]),
    ...        "edited_brake": np.zeros(2), "restart": np.zeros(2)}
    >>> [round(r.steering, 1) for r in map_readings_of(log)]
    [0.0, 0.1]
    """
    key = _digest(log)
    if key not in _REPLAYED:
        steering = np.asarray(log["steering"], dtype=np.float64)
        states, track = replay_states(log)
        readings = tuple(map_reading(track, s, float(v)) for s, v in zip(states, steering))
        if len(_REPLAYED) >= _CACHED:
            _REPLAYED.pop(next(iter(_REPLAYED)))
        _REPLAYED[key] = readings
    return list(_REPLAYED[key])


# --------------------------------------------------------------- readings of recorded runs
def restarted_before(log: Mapping[str, np.ndarray]) -> np.ndarray:
    """Per step: whether the car was restarted right before it (the previous step's
    misbehaviour restarted the run, :func:`~.loop.drive`).

    >>> restarted_before({"restart": np.array([0, 1, 0])}).tolist()
    [False, False, True]
    """
    restart = np.asarray(log.get("restart", ()), dtype=bool)
    return np.concatenate([[False], restart[:-1]]) if len(restart) else restart


def guard_view(log: Mapping[str, np.ndarray], column: str) -> np.ndarray:
    """A state column as the guard read it at each step of a recorded run: the state after the
    previous step (step 0: its own) — and after a restart the restarted car, at rest on the
    centreline (0 for ``cte``, ``heading_error`` and ``speed``; the log keeps the state before
    the restart, which no guard saw).

    >>> log = {"cte": np.array([0.1, 3.1, 0.2]), "restart": np.array([0, 1, 0])}
    >>> guard_view(log, "cte").tolist()
    [0.1, 0.1, 0.0]
    """
    values = np.asarray(log[column], dtype=np.float64)
    if not len(values):
        return values
    seen = np.concatenate([values[:1], values[:-1]])
    restarted = restarted_before(log)
    if len(restarted) == len(seen):
        seen[restarted] = 0.0
    return seen


def signal_inputs(name: str, log: Mapping[str, np.ndarray]) -> list[Any]:
    """The inputs vehicle signal ``name`` reads along a recorded run: the map readings for
    ``reference`` and ``risk`` (the run replayed on its track,
    :func:`~.reference_readings.map_readings_of`), else :func:`readings_of`.

    >>> log = {"cte": np.array([0.1]), "heading_error": np.zeros(1), "speed": np.ones(1),
    ...        "steering": np.zeros(1)}
    >>> type(signal_inputs("cte", log)[0]).__name__
    'VehicleReading'
    """
    return map_readings_of(log) if name in MAP_SIGNALS else readings_of(log)


def readings_of(log: Mapping[str, np.ndarray]) -> list[Any]:
    """The vehicle readings a guard saw along a recorded run: at step i the state the frame was
    taken in (:func:`guard_view`) with the command issued at step i.

    >>> log = {"cte": np.array([0.1, 0.2]), "heading_error": np.array([0.0, 0.01]),
    ...        "speed": np.array([5.0, 6.0]), "steering": np.array([0.0, 0.1])}
    >>> [round(r.cte, 2) for r in readings_of(log)]
    [0.1, 0.1]
    """
    from deepguard.monitors.vehicle import VehicleReading

    cte, heading = guard_view(log, "cte"), guard_view(log, "heading_error")
    speed = guard_view(log, "speed")
    steering = np.asarray(log["steering"], dtype=np.float64)
    return [
        VehicleReading(float(c), float(h), float(v), float(s), 1.0 / FPS, ROAD_HALF_WIDTH)
        for c, h, v, s in zip(cte, heading, speed, steering)
    ]
