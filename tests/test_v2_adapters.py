"""Multi-signal guards (issue 11, v2): Guard with {signal: monitor}, monitors of the vehicle
reading (OnReading) beside the frame's, faults per signal, and GuardedEnv's reading_fn."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from deepguard.enforcer import Enforcer, EnforcerError, Guard, OnReading, compile_spec
from deepguard.proofs import prove
from deepguard.specs import Verdict, load_spec, shipped_spec_path

ROOT = Path(__file__).resolve().parents[1]
TWO = compile_spec(load_spec(ROOT / "examples" / "specs" / "v2-two-signals.yaml"))
V1 = compile_spec(load_spec(shipped_spec_path()))
# nominal: below B1 of each signal (novelty B1 = 0.05, uncertainty B1 = 0.2)
NOMINAL_NOVELTY = st.floats(0.0, 0.0499)
NOMINAL_UNCERTAINTY = st.floats(0.0, 0.199)
SHARED = Enforcer(TWO), Enforcer(TWO)  # reset by each example (building one takes ~50 ms)
READ = OnReading(field="uncertainty")  # the uncertainty the car reports with each step
COMMANDS = st.tuples(st.floats(-1.0, 1.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0))


class Fixed:
    """A monitor that returns the values it is given, one per step (the last one repeats)."""

    def __init__(self, *values: Any) -> None:
        self.values, self.t, self.resets = values, 0, 0

    def reset(self) -> None:
        self.t, self.resets = 0, self.resets + 1

    def step(self, frame: object) -> Any:
        value = self.values[min(self.t, len(self.values) - 1)]
        self.t += 1
        if isinstance(value, Exception):
            raise value
        return value


def _is_fail_safe(out: Any) -> bool:
    d = out.decision
    return d.fault and d.state == "stop" and d.command.throttle == 0.0 and d.command.brake >= 0.8


def test_a_raising_monitor_is_a_recorded_fail_safe_fault_of_its_signal() -> None:
    enforcer = Enforcer(TWO)
    monitors = {"novelty": Fixed(0.01), "uncertainty": Fixed(RuntimeError("GPU lost"))}
    guard = Guard(monitors, enforcer)
    out = guard.step(None, (0.1, 0.9, 0.0), 8.0)
    assert _is_fail_safe(out)
    assert out.verdict["uncertainty"].fault and not isinstance(out.verdict["novelty"], Verdict)
    assert "uncertainty: monitor raised RuntimeError: GPU lost" in out.decision.reason
    assert out.decision.band == "novelty=N uncertainty=fault"
    assert enforcer.audit.records[-1].fault


@given(st.lists(st.tuples(NOMINAL_NOVELTY, NOMINAL_UNCERTAINTY, COMMANDS), min_size=1))
def test_the_guard_is_the_identity_on_nominal_signals(steps: list) -> None:
    novelty = Fixed(*[n for n, _, _ in steps])
    guard = Guard({"novelty": novelty, "uncertainty": READ}, SHARED[0])
    guard.reset()
    for _, uncertainty, command in steps:
        out = guard.step(None, command, 8.0, reading={"uncertainty": uncertainty})
        assert tuple(out.command) == command and not out.decision.intervened
        assert out.decision.state == "NOMINAL"


@pytest.mark.parametrize(
    ("monitors", "reading", "why"),
    [
        ({"novelty": Fixed(0.01)}, {"uncertainty": 0.1}, "uncertainty: missing"),
        ({"novelty": Fixed(0.01), "uncertainty": READ}, None, "no vehicle reading"),
        ({"novelty": Fixed(0.01), "uncertainty": READ}, {}, "has no 'uncertainty'"),
        ({"novelty": Fixed(0.01), "uncertainty": READ}, Verdict.faulted("CAN bus"), "CAN bus"),
        ({"novelty": Fixed(0.01), "uncertainty": READ}, [("uncertainty", 0.1)], "no attribute"),
        (
            {"novelty": Fixed(0.01), "uncertainty": OnReading(Fixed(ValueError("NaN odometry")))},
            {"uncertainty": 0.1},
            "NaN odometry",
        ),
    ],
)
def test_a_signal_without_a_monitor_or_a_bad_reading_is_a_fault(
    monitors: dict, reading: Any, why: str
) -> None:
    enforcer = Enforcer(TWO)
    out = Guard(monitors, enforcer).step(None, (0.0, 0.9, 0.0), 8.0, reading=reading)
    assert _is_fail_safe(out) and why in out.decision.reason
    assert len(enforcer.audit) == 1


@given(
    st.lists(
        st.tuples(
            st.one_of(st.floats(0.0, 0.1), st.sampled_from(["N", "B2", "B3"])),
            st.floats(0.0, 0.8),
            st.floats(0.0, 30.0),
            st.sampled_from(["none", "none", "takeover", "reengage"]),
        ),
        min_size=1,
        max_size=40,
    )
)
def test_a_guard_gives_the_enforcers_decisions_on_the_merged_mapping(steps: list) -> None:
    novelty = Fixed(*[n for n, *_ in steps])
    guard, direct = Guard({"novelty": novelty, "uncertainty": READ}, SHARED[0]), SHARED[1]
    guard.reset()
    direct.reset()
    for novelty, uncertainty, speed, human in steps:
        out = guard.step(None, (0.0, 0.6, 0.0), speed, human, reading={"uncertainty": uncertainty})
        expected = direct.step(
            {"novelty": novelty, "uncertainty": uncertainty}, (0.0, 0.6, 0.0), speed, human
        )
        assert out.decision == expected


def test_one_monitor_of_several_signals_gives_the_enforcer_its_mapping() -> None:
    guard = Guard(Fixed({"novelty": 0.07, "uncertainty": 0.1}), Enforcer(TWO))  # two-headed
    out = guard.step(None, (0.0, 0.9, 0.0), 8.0)
    assert out.decision.band == "novelty=B3 uncertainty=N" and not out.decision.fault
    assert out.decision.state == "stop" and out.command.throttle == 0.0


def test_the_reading_monitors_are_stepped_on_the_reading_the_frame_ones_on_the_frame() -> None:
    class Seen(Fixed):
        def step(self, frame: object) -> Any:
            self.got = frame
            return super().step(frame)

    camera, drift = Seen(0.01), Seen(0.1)
    guard = Guard({"novelty": camera, "uncertainty": OnReading(drift)}, Enforcer(TWO))
    assert guard.reading_signals == ("uncertainty",)
    out = guard.step("frame", (0.0, 0.9, 0.0), 8.0, reading="reading")
    assert (camera.got, drift.got) == ("frame", "reading") and not out.decision.fault
    assert set(guard.monitors) == {"novelty", "uncertainty"}


def test_a_monitor_mapping_must_name_the_specs_signals() -> None:
    with pytest.raises(EnforcerError, match="unknown signal.*'speed'.*novelty, uncertainty"):
        Guard({"novelty": Fixed(0.0), "speed": Fixed(0.0)}, Enforcer(TWO))
    with pytest.raises(EnforcerError, match="unknown signal.*'drift'.*novelty"):
        Guard({"drift": Fixed(0.0)}, Enforcer(V1))
    # a v1 spec reads one signal, novelty: its monitor may be given by name too
    guard = Guard({"novelty": Fixed(0.07)}, Enforcer(V1))
    assert guard.step(None, (0.0, 0.7, 0.0), 10.0).decision.state == "L3"


def test_a_v1_guard_reads_no_vehicle_reading() -> None:
    enforcer = Enforcer(V1)
    guard = Guard(Fixed(Verdict(zone=0, score=0.0, error=0.0)), enforcer)
    assert guard.reading_signals == ()
    out = guard.step(None, (0.2, 0.7, 0.0), 10.0, reading={"drift": 0.1})
    assert out.command == (0.2, 0.7, 0.0) and not out.decision.fault


def test_on_reading_takes_a_monitor_or_a_field() -> None:
    with pytest.raises(EnforcerError, match="not both or neither"):
        OnReading()
    with pytest.raises(EnforcerError, match="not both or neither"):
        OnReading(Fixed(0.0), field="drift")


def test_reset_resets_every_monitor_and_the_enforcer() -> None:
    novelty, uncertainty = Fixed(0.07), Fixed(0.1)
    guard = Guard({"novelty": novelty, "uncertainty": OnReading(uncertainty)}, Enforcer(TWO))
    assert guard.step(None, (0.0, 0.5, 0.0), 8.0).decision.state == "stop"
    guard.reset()
    assert (novelty.resets, uncertainty.resets, guard.enforcer.state) == (1, 1, "NOMINAL")


def test_the_gymnasium_wrapper_passes_reading_fn_and_survives_it_raising() -> None:
    gym = pytest.importorskip("gymnasium")
    import numpy as np

    from deepguard.enforcer.gym import GuardedEnv

    class Straight(gym.Env):  # a tiny env: the observation is the step count
        observation_space = gym.spaces.Box(0.0, 1e6, (1,), dtype=np.float64)
        action_space = gym.spaces.Box(-1.0, 1.0, (3,), dtype=np.float64)

        def reset(self, *, seed: Any = None, options: Any = None) -> tuple:
            self.t = 0
            return np.zeros(1), {}

        def step(self, action: Any) -> tuple:
            self.t += 1
            return np.full(1, self.t), 0.0, False, False, {"action": action}

    drift = {"uncertainty": 0.1}

    def reading(env: Any) -> dict:
        if env.unwrapped.t == 1:  # asked before the second step
            raise OSError("IMU offline")
        return drift

    monitors = {"novelty": Fixed(0.01), "uncertainty": READ}
    env = GuardedEnv(
        Straight(), monitors, Enforcer(prove(TWO)), lambda env: 8.0, reading_fn=reading
    )
    env.reset()
    reports = [env.step(np.array([0.0, 0.6, 0.0]))[4] for _ in range(3)]
    first, second, third = (r["deepguard"] for r in reports)
    assert first["state"] == "NOMINAL" and first["verdict"] == {"novelty": 0.01, **drift}
    assert not first["intervened"] and reports[0]["action"].tolist() == [0.0, 0.6, 0.0]
    assert second["state"] == "stop" and "IMU offline" in second["reason"]
    assert reports[1]["action"][1] == 0.0 and third["state"] == "stop"  # latched, still running


def test_the_multi_signal_loop_example_runs_and_shows_each_kind_of_response() -> None:
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "multi_signal_loop.py")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    out = done.stdout
    assert "proved" in out and "VIOLATED" not in out.split("\n")[0]
    for shown in ("drift=HIGH   limit.r0", "DISENGAGED", "MANUAL", "novelty=fault drift=N, stop"):
        assert shown in out, shown
