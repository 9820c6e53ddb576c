"""A guarded episode through the unchanged gymnasium wrapper: a car stands in the lane, an ADS
that never brakes hits it unguarded; the traffic guard (TTC decides braking), stepped by
GuardedEnv around HighwayDrive, brakes before the collision and stops the car."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from deepguard.enforcer import Enforcer, EnforcerError, OnReading
from deepguard.specs import Verdict
from deepguard.testbed.highway.env import HighwayConfig, HighwayDrive
from deepguard.testbed.highway.guards import load_highway_guard
from deepguard.testbed.highway.loop import guarded_env
from deepguard.testbed.highway.signals import vehicle_monitor

from .conftest import TRAFFIC, BlindADS, place_stopped_car


class CalmCamera:
    """A camera monitor that finds every frame familiar (the scenario is about the TTC)."""

    bands = None

    def reset(self) -> None:
        pass

    def step(self, obs: Any) -> Verdict:
        return Verdict(zone=0, score=0.0, error=0.0)


def traffic_guard() -> tuple[dict[str, Any], Enforcer]:
    plan = load_highway_guard(str(TRAFFIC))
    monitors: dict[str, Any] = {"novelty": CalmCamera()}
    bands = {}
    for name in ("ttc", "offset"):
        mon = vehicle_monitor(name)
        bands[name] = mon.fit_bands(np.linspace(0.0, 0.2, 50), signal=plan.spec.signals[name])
        monitors[name] = OnReading(mon)
    novelty = plan.spec.signals["novelty"].resolve(lambda far: {0.05: 1.0, 0.01: 2.0}[far])
    return monitors, Enforcer(plan.automaton, bands={**bands, "novelty": novelty})


def crash_step(env: Any, step: Any) -> int | None:
    ads = BlindADS(env)
    for i in range(60):
        _, _, terminated, _, _ = step(ads.act(None))
        if terminated:
            return i
    return None


def test_unguarded_crashes_guarded_brakes_first() -> None:
    env = HighwayDrive(HighwayConfig(vehicles=2))
    env.reset(seed=5)
    place_stopped_car(env, ahead=100.0)
    crashed_at = crash_step(env, env.step)
    assert crashed_at is not None and env.state().crashed

    genv = guarded_env(HighwayDrive(HighwayConfig(vehicles=2)), *traffic_guard())
    genv.reset(seed=5)
    place_stopped_car(genv.env, ahead=100.0)
    ads, infos = BlindADS(genv.env), []
    for _ in range(60):
        _, _, terminated, _, info = genv.step(ads.act(None))
        infos.append(info["deepguard"])
        assert not terminated, "the guarded car collided"
    assert not genv.env.state().crashed
    braking = [i for i, g in enumerate(infos) if g["edited_action"][2] >= 0.5]
    assert braking and braking[0] < crashed_at  # it braked before the unguarded crash
    assert infos[braking[0]]["band"].split()[1].startswith("ttc=B")
    assert genv.env.state().speed < 0.5 and infos[-1]["handover"]  # stopped, hands over


def test_the_wrapper_is_refused_at_highway_envs_video_rate() -> None:
    """highway-env's render_fps is twice its policy rate: GuardedEnv checked the spec's 5 fps
    against 10 and refused the guard until it took control_fps (the wrapper finding)."""
    from deepguard.enforcer.gym import GuardedEnv

    env = HighwayDrive(HighwayConfig(vehicles=1))
    monitors, enforcer = traffic_guard()
    assert env.metadata["render_fps"] == 2 * env.config.policy_hz
    with pytest.raises(EnforcerError, match="frame rate"):
        GuardedEnv(env, monitors, enforcer, speed_fn=lambda e: e.state().speed)
    GuardedEnv(env, monitors, enforcer, speed_fn=lambda e: e.state().speed, control_fps=5)
