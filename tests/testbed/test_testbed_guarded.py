"""GuardedEnv and Guard: transparency under nominal verdicts, edits under anomalies."""

from __future__ import annotations

import numpy as np

from deepguard.enforcer import Enforcer, compile_spec
from deepguard.specs import Verdict
from deepguard.testbed.guarded import INFO_KEY, Guard, GuardedEnv
from deepguard.testbed.sim import make_env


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
    raw, wrapped = make_env(), GuardedEnv(make_env(), Scripted([0]), Enforcer(compile_spec(spec)))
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


def test_wrapper_brakes_on_b3_and_reports(spec) -> None:
    env = GuardedEnv(make_env(), Scripted([0] * 60 + [4] * 200), Enforcer(compile_spec(spec)))
    env.reset(seed=3)
    for _ in range(60):
        env.step(np.array([0.0, 1.0, 0.0]))
    _, _, _, _, info = env.step(np.array([0.0, 1.0, 0.0]))
    d = info[INFO_KEY]
    assert d["level"] == 3 and d["intervened"]
    assert d["edited_action"][1] == 0.0 and d["edited_action"][2] >= 0.8
    for _ in range(200):
        _, _, _, _, info = env.step(np.array([0.0, 1.0, 0.0]))
        if info[INFO_KEY]["handover"]:
            break
    assert info[INFO_KEY]["handover"]
    env.human_event("takeover")
    _, _, _, _, info = env.step(np.array([0.0, 0.2, 0.0]))
    assert info[INFO_KEY]["mode"] == "manual"
    env.close()


def test_plain_loop_guard(spec) -> None:
    guard = Guard(Scripted([0, 4]), Enforcer(compile_spec(spec)))
    frame = np.zeros((96, 96, 3), np.uint8)
    assert tuple(guard.step(frame, (0.1, 0.7, 0.0), 5.0).command) == (0.1, 0.7, 0.0)
    out = guard.step(frame, (0.1, 0.7, 0.0), 5.0)
    assert out.command.throttle == 0.0 and out.decision.level == 3


def test_skip_frames_and_anomaly_env(spec) -> None:
    from deepguard.testbed.anomalies import AnomalyConfig, Ramp
    from deepguard.testbed.guarded import AnomalyEnv

    fog = AnomalyConfig(kind="fog", ramp=Ramp(start=0, duration=1))
    mon = Scripted([0])
    env = GuardedEnv(AnomalyEnv(make_env(), fog), mon, Enforcer(compile_spec(spec)), skip_frames=3)
    obs, _ = env.reset(seed=2)
    assert env.env.t == 3 and obs.mean() > 150  # foggy
    env.step(np.array([0.0, 0.1, 0.0]))
    assert len(mon.frames) == 1 and np.array_equal(mon.frames[0], obs)
    env.close()
