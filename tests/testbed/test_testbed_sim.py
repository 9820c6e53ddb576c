"""CarRacing adapter: seeded tracks, identical fast rendering, state, restarts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deepguard.testbed.sim import ROAD_HALF_WIDTH, CarRacingSim, Track


def _drive(sim: CarRacingSim, n: int) -> list[np.ndarray]:
    frames = []
    for i in range(n):
        frames.append(sim.step(np.array([0.4 * math.sin(i / 15), 0.3, 0.0])))
    return frames


def test_same_seed_same_track_and_frames() -> None:
    a, b = CarRacingSim(seed=11), CarRacingSim(seed=11)
    fa, fb = a.reset(), b.reset()
    assert np.array_equal(fa, fb)
    assert np.array_equal(a.track.xy, b.track.xy)
    assert all(np.array_equal(x, y) for x, y in zip(_drive(a, 20), _drive(b, 20)))
    c = CarRacingSim(seed=12)
    c.reset()
    assert not np.array_equal(a.track.xy[:5], c.track.xy[:5])


def test_culling_renderer_is_pixel_identical_to_stock() -> None:
    fast, stock = CarRacingSim(seed=4, fast=True), CarRacingSim(seed=4, fast=False)
    fast.reset(), stock.reset()
    for x, y in zip(_drive(fast, 90), _drive(stock, 90)):  # through the zoom-in and beyond
        assert np.array_equal(x, y)


def test_state_on_start_and_restart() -> None:
    sim = CarRacingSim(seed=2)
    sim.reset()
    for _ in range(60):
        sim.step(np.array([0.0, 0.0, 0.0]))
    st = sim.state()
    assert st.wheels_on_road == 4 and st.wheels_off_road == 0
    assert abs(st.cte) < 1.0 and st.speed < 0.5
    assert abs(st.heading_error) < 0.3
    for _ in range(150):  # steer off the road
        sim.step(np.array([1.0, 0.6, 0.0]))
    assert abs(sim.state().cte) > ROAD_HALF_WIDTH or sim.state().wheels_on_road < 4
    sim.restart()
    st = sim.state()
    assert st.wheels_on_road == 4 and abs(st.cte) < 0.5 and st.speed < 0.5
    assert sim.restarts == 1


def test_track_cross_track_sign_and_lookahead() -> None:
    square = np.array([[0, 0, 0, 0], [0, 0, 10, 0], [0, 0, 10, 10], [0, 0, 0, 10]], float)
    t = Track(square)
    cte, i, frac = t.cross_track(5.0, 1.0)  # left of the first (eastward) segment
    assert cte == pytest.approx(1.0) and i == 0 and frac == pytest.approx(0.5)
    assert t.cross_track(5.0, -2.0)[0] == pytest.approx(-2.0)
    assert np.allclose(t.point_ahead(0, 0.5, 10.0), [10.0, 5.0])
    assert t.length == pytest.approx(40.0)
