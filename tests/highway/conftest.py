"""Fixtures of the highway-env tests: skipped where highway-env is not installed."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("highway_env")
pytest.importorskip("torch")

ROOT = Path(__file__).resolve().parents[2]
TRAFFIC = ROOT / "examples" / "specs" / "highway-traffic.yaml"
PAPER = ROOT / "examples" / "specs" / "highway-paper.yaml"


def place_stopped_car(env: Any, ahead: float = 70.0) -> Any:
    """Put a car standing still ``ahead`` metres in front of the ego, in its lane; every other
    vehicle is removed (a scripted scenario)."""
    from highway_env.vehicle.kinematics import Vehicle

    road_env = env.road_env
    ego = road_env.vehicle
    road_env.road.vehicles = [ego]
    lane = road_env.road.network.get_lane(ego.lane_index)
    s, _ = lane.local_coordinates(ego.position)
    stopped = Vehicle(road_env.road, lane.position(s + ahead, 0.0), lane.heading_at(s), 0.0)
    road_env.road.vehicles.append(stopped)
    env.refresh()
    return stopped


class BlindADS:
    """An ADS that keeps its lane by the radar-free expert's steering and never brakes."""

    def __init__(self, env: Any) -> None:
        from deepguard.testbed.highway.expert import LaneKeepingACC

        self.env, self.expert = env, LaneKeepingACC()

    def reset(self) -> None:
        pass

    def act(self, obs: Any) -> np.ndarray:
        state = self.env.state()._replace(gap=math.inf, closing_speed=0.0)
        steer = self.expert.act(state)[0]
        return np.array([steer, 0.2, 0.0])


@pytest.fixture()
def env() -> Any:
    from deepguard.testbed.highway.env import HighwayConfig, HighwayDrive

    e = HighwayDrive(HighwayConfig(vehicles=3))
    yield e
    e.close()
