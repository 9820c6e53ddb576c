"""The highway environment wrapper: pedal actions, the rendered view (also under
SDL_VIDEODRIVER=dummy, where highway-env itself draws nothing), the vehicle state."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np

from deepguard.testbed.highway.env import HighwayConfig, command_to_action, radar

from .conftest import BlindADS, place_stopped_car


def test_pedals_map_to_highway_env_acceleration() -> None:
    cfg = HighwayConfig(max_accel=3.0, max_brake=6.0)
    assert command_to_action((0.0, 1.0, 0.0), cfg).tolist() == [0.5, 0.0]
    assert command_to_action((0.0, 0.0, 1.0), cfg).tolist() == [-1.0, 0.0]
    assert command_to_action((-2.0, 0.5, 0.5), cfg).tolist() == [-0.25, -1.0]  # clipped


def test_the_view_is_drawn_under_the_dummy_video_driver() -> None:
    code = (
        "import os; os.environ['SDL_VIDEODRIVER'] = 'dummy'\n"
        "from deepguard.testbed.highway.env import HighwayDrive, HighwayConfig\n"
        "e = HighwayDrive(HighwayConfig(vehicles=2)); o, _ = e.reset(seed=1)\n"
        "print(int(o['camera'].max()), int(o['camera'].min()))"
    )
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    hi, lo = map(int, out.stdout.split())
    assert hi > 200 and lo < 120  # lane markings and road surface, not a black frame


def test_state_sees_the_car_ahead_and_the_collision(env) -> None:
    env.reset(seed=2)
    place_stopped_car(env, ahead=40.0)
    state = env.state()
    assert 30.0 < state.gap < 40.0 and state.closing_speed > 20.0
    assert math.isclose(state.ttc, state.gap / state.closing_speed)
    assert radar(state)[1] == np.float32(state.gap / 100.0)
    ads = BlindADS(env)
    for _ in range(40):
        _, _, terminated, _, _ = env.step(ads.act(None))
        if terminated:
            break
    assert terminated and env.state().crashed


def test_lateral_offset_sign(env) -> None:
    env.reset(seed=3)
    for _ in range(8):
        env.step((-1.0, 0.3, 0.0))  # steer left
    assert env.state().offset > 0.2
