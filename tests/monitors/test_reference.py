"""Reference disagreement: pure pursuit on the map's centreline, the disagreement's bounds and
symmetry, faults on readings without a pose or a map, and save/load."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from deepguard.monitors import SignalError, SignalMonitor, VehicleReading
from deepguard.monitors.reference import (
    MapReading,
    PurePursuit,
    ReferenceDisagreement,
    disagreement,
    point_along,
)

angles = st.floats(-math.pi, math.pi)
coords = st.floats(-500.0, 500.0)
speeds = st.floats(0.0, 40.0)
commands = st.floats(-3.0, 3.0)


def straight(x: float, y: float, direction: float, length: float = 60.0) -> np.ndarray:
    """A straight centreline from (x, y) along ``direction``."""
    return np.array([[x, y], [x + length * math.cos(direction), y + length * math.sin(direction)]])


def reading(
    x: float, y: float, heading: float, path: np.ndarray, speed: float = 15.0, steer: float = 0.0
) -> MapReading:
    return MapReading(0.0, 0.0, speed, steer, 0.02, 40 / 6, x, y, heading, path)


@given(x=coords, y=coords, direction=angles, speed=speeds)
def test_pure_pursuit_on_a_straight_centreline_steers_zero(
    x: float, y: float, direction: float, speed: float
) -> None:
    r = reading(x, y, direction, straight(x, y, direction), speed)
    assert PurePursuit().steer(r) == pytest.approx(0.0, abs=1e-9)


@given(offset=st.floats(0.2, 5.0), speed=speeds, direction=angles)
def test_pure_pursuit_steers_back_towards_the_centreline(
    offset: float, speed: float, direction: float
) -> None:
    # the car is `offset` m left of the line (CCW normal), heading along it: steer right (+)
    nx, ny = -math.sin(direction), math.cos(direction)
    path = straight(0.0, 0.0, direction)
    left = PurePursuit().steer(reading(offset * nx, offset * ny, direction, path, speed))
    right = PurePursuit().steer(reading(-offset * nx, -offset * ny, direction, path, speed))
    assert left > 0.0 > right
    assert left == pytest.approx(-right, abs=1e-9)  # mirror images steer opposite


@given(bend=st.floats(-1.2, 1.2), speed=speeds)
def test_a_mirrored_bend_gives_the_opposite_command_and_sign_flips_the_convention(
    bend: float, speed: float
) -> None:
    def lane(b: float) -> np.ndarray:
        return np.array([[0.0, 0.0], [5.0, 0.0], [5.0 + 30 * math.cos(b), 30 * math.sin(b)]])

    pp, flipped = PurePursuit(), PurePursuit(sign=1.0)
    a = pp.steer(reading(0.0, 0.0, 0.0, lane(bend), speed))
    b = pp.steer(reading(0.0, 0.0, 0.0, lane(-bend), speed))
    assert a == pytest.approx(-b, abs=1e-9)
    assert flipped.steer(reading(0.0, 0.0, 0.0, lane(bend), speed)) == pytest.approx(-a)
    assert -1.0 <= a <= 1.0


@given(a=commands, b=commands)
def test_disagreement_is_symmetric_and_bounded(a: float, b: float) -> None:
    d = disagreement(a, b)
    assert d == disagreement(b, a)
    assert 0.0 <= d <= 2.0
    assert disagreement(a, a) == 0.0


@given(steers=st.lists(commands, min_size=1, max_size=30), window=st.integers(1, 8))
def test_the_score_is_the_windowed_mean_of_the_disagreement(
    steers: list[float], window: int
) -> None:
    stage = ReferenceDisagreement(window=window)
    path = straight(0.0, 0.0, 0.0)
    scores = [stage.update(reading(0.0, 0.0, 0.0, path, steer=s)) for s in steers]
    clipped = [min(1.0, max(-1.0, s)) for s in steers]  # the reference steers 0 here
    expected = np.mean(np.abs(clipped[-window:]))
    assert scores[-1] == pytest.approx(expected)
    assert stage.raw == pytest.approx(clipped[-1]) and stage.reference == 0.0
    assert all(0.0 <= s <= 2.0 for s in scores)


def test_a_reading_without_a_pose_or_a_map_is_a_fault_never_an_exception() -> None:
    mon = SignalMonitor(ReferenceDisagreement(), name="reference")
    mon.fit_bands(np.zeros(10), cuts={"B1": 0.5})
    plain = VehicleReading(0.0, 0.0, 10.0, 0.1, 0.02, 40 / 6)
    assert mon.step(plain).fault and "path" in mon.step(plain).reason
    good = reading(0.0, 0.0, 0.0, straight(0.0, 0.0, 0.0))
    for bad in (
        good._replace(path=np.zeros((1, 2))),
        good._replace(path=[[0.0, 0.0], [math.nan, 1.0]]),
        good._replace(path="map"),
        good._replace(x=math.inf),
        good._replace(speed=-1.0),
        good._replace(steering=None),
    ):
        verdict = mon.step(bad)
        assert verdict.fault and verdict.reason.startswith("reference")
    assert mon.step(good).zone == 0


def test_the_vehicle_stages_read_a_map_reading_as_a_vehicle_reading() -> None:
    from deepguard.monitors import CrossTrackError

    r = reading(0.0, 0.0, 0.0, straight(0.0, 0.0, 0.0))._replace(cte=-1.5)
    assert CrossTrackError().update(r) == 1.5


def test_point_along_walks_the_polyline_and_stops_at_its_end() -> None:
    path = np.array([[0.0, 0.0], [0.0, 0.0], [4.0, 0.0], [4.0, 3.0]])  # a zero-length segment
    assert point_along(path, 2.0).tolist() == [2.0, 0.0]
    assert point_along(path, 6.0).tolist() == [4.0, 2.0]
    assert point_along(path, 100.0).tolist() == [4.0, 3.0]


@pytest.mark.parametrize(
    "kwargs",
    [{"window": 0}, {"window": True}, {"lookahead": 0.0}, {"gain": math.inf}, {"sign": 0.5}],
)
def test_bad_parameters_are_refused(kwargs: dict[str, object]) -> None:
    with pytest.raises(SignalError):
        ReferenceDisagreement(**kwargs)


def test_a_saved_reference_signal_loads_with_its_controller_and_bands(tmp_path) -> None:
    stage = ReferenceDisagreement(window=3, lookahead=8.0, gain=1.5)
    mon = SignalMonitor(stage, name="reference")
    mon.fit_bands([0.01 + 0.001 * (i % 37) for i in range(500)], far={"B1": 0.01})
    loaded = SignalMonitor.load(mon.save(tmp_path))
    assert loaded.stage.config() == stage.config() and loaded.bands == mon.bands
    r = reading(0.0, 1.0, 0.1, straight(0.0, 0.0, 0.0), steer=0.3)
    assert loaded.step(r) == mon.step(r)
