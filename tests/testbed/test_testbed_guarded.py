"""GuardedEnv and Guard: transparency under nominal verdicts, edits under anomalies."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from deepguard.enforcer import INFO_KEY, Enforcer, Guard, compile_spec
from deepguard.enforcer.gym import GuardedEnv
from deepguard.proofs import prove
from deepguard.specs import Verdict
from deepguard.testbed.guarded import AnomalyEnv, GuardedCarRacing
from deepguard.testbed.sim import ZOOM_FRAMES, car_speed, make_env


class Scripted:
    def __init__(self, bands: list[int]) -> None:
        self.bands, self.i, self.frames = bands, 0, []

    def reset(self) -> None:
        self.i = 0

    def step(self, frame: np.ndarray) -> Verdict:
        self.frames.append(frame)
        b = self.bands[min(self.i, len(self.bands) - 1)]
        self.i += 1
        return Verdict(zone=b, score=float(b), error=float(b))


def test_wrapper_is_transparent_when_nominal(spec) -> None:
    raw = make_env()
    wrapped = GuardedCarRacing(make_env(), Scripted([0]), Enforcer(prove(compile_spec(spec))), 0)
    raw.reset(seed=7)
    obs, _ = wrapped.reset(seed=7)
    for i in range(30):
        a = np.array([0.3 * np.sin(i), 0.5, 0.0], dtype=np.float32)
        o1, r1, *_ = raw.step(a)
        o2, r2, _, _, info = wrapped.step(a)
        assert np.array_equal(o1, o2) and r1 == r2
        d = info[INFO_KEY]
        assert d["state"] == "NOMINAL" and not d["intervened"]
        assert np.array_equal(d["edited_action"], a)
    # the monitor saw the observation the agent acted on
    assert np.array_equal(wrapped.monitor.frames[0], obs)


def test_wrapper_brakes_on_b3_stops_and_hands_over(spec) -> None:
    env = GuardedCarRacing(
        make_env(), Scripted([0] * 60 + [4] * 400), Enforcer(prove(compile_spec(spec)))
    )
    env.reset(seed=3)
    for _ in range(60):
        env.step(np.array([0.0, 1.0, 0.0]))
    assert env.vehicle_speed() > 5.0  # it was moving when B3 came
    _, _, _, _, info = env.step(np.array([0.0, 1.0, 0.0]))
    d = info[INFO_KEY]
    assert d["level"] == 3 and d["intervened"]
    assert d["edited_action"][1] == 0.0 and d["edited_action"][2] >= 0.8
    for _ in range(400):
        _, _, _, _, info = env.step(np.array([0.0, 1.0, 0.0]))
        if info[INFO_KEY]["handover"]:
            break
    assert info[INFO_KEY]["handover"]  # only once the car stood still
    assert env.vehicle_speed() <= spec.vehicle.stop_speed
    env.human_event("takeover")
    _, _, _, _, info = env.step(np.array([0.0, 0.2, 0.0]))
    assert info[INFO_KEY]["mode"] == "manual"
    env.close()


def test_an_unknown_speed_keeps_braking_and_never_disengages(spec) -> None:
    env = GuardedEnv(
        make_env(), Scripted([4]), Enforcer(prove(compile_spec(spec))), lambda e: math.nan
    )
    env.reset(seed=3)
    for _ in range(300):  # long enough for the car to stop (see the test above)
        _, _, _, _, info = env.step(np.array([0.0, 1.0, 0.0]))
        d = info[INFO_KEY]
        assert d["state"] == "L3" and not d["handover"] and d["edited_action"][2] >= 0.8
    env.close()


def test_the_speed_function_is_required(spec) -> None:
    with pytest.raises(TypeError):
        GuardedEnv(make_env(), Scripted([0]), Enforcer(prove(compile_spec(spec))))  # type: ignore[call-arg]


def test_guarded_env_is_one_class_subclassable_and_a_gym_wrapper() -> None:
    import deepguard.enforcer

    assert deepguard.enforcer.GuardedEnv is GuardedEnv
    assert issubclass(GuardedEnv, gym.Wrapper) and issubclass(GuardedCarRacing, GuardedEnv)


def test_carracing_version_skips_the_zoom_and_reads_the_car(spec) -> None:
    mon = Scripted([0])
    env = GuardedCarRacing(make_env(), mon, Enforcer(prove(compile_spec(spec))))
    obs, _ = env.reset(seed=4)
    raw = make_env()
    raw.reset(seed=4)
    for _ in range(ZOOM_FRAMES):
        zoomed, *_ = raw.step(np.zeros(3, np.float32))
    assert np.array_equal(obs, zoomed)
    for _ in range(40):
        env.step(np.array([0.0, 0.8, 0.0]))
    assert env.vehicle_speed() == car_speed(env) > 1.0
    env.close()
    raw.close()


def test_plain_loop_guard(spec) -> None:
    guard = Guard(Scripted([0, 4]), Enforcer(prove(compile_spec(spec))))
    frame = np.zeros((96, 96, 3), np.uint8)
    assert tuple(guard.step(frame, (0.1, 0.7, 0.0), 5.0).command) == (0.1, 0.7, 0.0)
    out = guard.step(frame, (0.1, 0.7, 0.0), 5.0)
    assert out.command.throttle == 0.0 and out.decision.level == 3


def test_skip_frames_and_anomaly_env(spec) -> None:
    from deepguard.testbed.anomalies import AnomalyConfig, Ramp

    fog = AnomalyConfig(kind="fog", ramp=Ramp(start=0, duration=1))
    mon = Scripted([0])
    env = GuardedCarRacing(AnomalyEnv(make_env(), fog), mon, Enforcer(prove(compile_spec(spec))), 3)
    obs, _ = env.reset(seed=2)
    assert env.env.t == 3 and obs.mean() > 150  # foggy
    env.step(np.array([0.0, 0.1, 0.0]))
    assert len(mon.frames) == 1 and np.array_equal(mon.frames[0], obs)
    env.close()
