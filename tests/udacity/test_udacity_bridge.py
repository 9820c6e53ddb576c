"""The bridge without sockets: ADS → monitor → enforcer per telemetry, O′ = O on nominal
frames, the fail-safe on anomalous and unusable ones, the run CSV and the audit log."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from deepguard.enforcer import Enforcer, compile_spec
from deepguard.specs import Verdict, load_spec, shipped_spec_path
from deepguard.testbed.recording import FIELDS, read_run
from deepguard.testbed.udacity.bridge import BridgeConfig, UdacityBridge
from deepguard.testbed.udacity.protocol import MANUAL, STEER, wire_command
from deepguard.testbed.udacity.replay import recording_payloads, telemetry_payload
from deepguard.testbed.udacity.synthetic import road_frame


def _reply_command(reply: dict[str, str]) -> tuple[float, float, float]:
    return float(reply["steering_angle"]), float(reply["throttle"]), float(reply["brake"])


def test_nominal_frames_pass_unedited(rig, unseen: Path) -> None:
    bridge = rig.bridge
    bridge.connect()
    frames = [bridge.process(m) for m in recording_payloads(unseen)]
    assert all(f.event == STEER and not f.decision.fault for f in frames)
    nominal = [f for f in frames if f.verdict.zone == 0 and f.decision.state == "NOMINAL"]
    assert len(nominal) >= 0.5 * len(frames)  # unseen nominal frames, a calibrated monitor
    for f in nominal:
        assert f.decision.edit.is_identity and not f.decision.intervened
        assert tuple(f.decision.command) == f.command  # O′ = O, bit for bit
        assert _reply_command(f.reply) == wire_command(f.command)
        assert f.reply["confidence"] == "1"


def test_fog_is_braked_from_its_first_frame(rig) -> None:
    bridge = rig.bridge
    bridge.connect()
    clear = [bridge.process(telemetry_payload(road_frame(0, 0), speed=20.0)) for _ in range(3)]
    assert all(_reply_command(f.reply)[1] > 0 for f in clear)
    foggy = [bridge.process(telemetry_payload(road_frame(0, 0, fog=0.8), speed=20.0))]
    foggy += [bridge.process(telemetry_payload(road_frame(0, 0, fog=0.8), speed=15.0))]
    for f in foggy:
        steer, throttle, brake = _reply_command(f.reply)
        assert f.decision.level == 3 and f.reply["confidence"] == "-1"
        assert throttle <= -0.8 and brake >= 0.8  # throttle capped to 0, emergency brake
        assert steer == f.command[0]  # the guard brakes, it does not steer


class _Always:
    """A monitor that gives the same verdict on every frame."""

    def __init__(self, zone: int) -> None:
        self.zone = zone

    def reset(self) -> None:
        pass

    def step(self, frame: Any) -> Verdict:
        return Verdict(zone=self.zone, score=float(self.zone), error=float(self.zone))


class _Cruise:
    name, frame_shape = "cruise", (160, 320, 3)

    def __init__(self, fail: bool = False) -> None:
        self.fail = fail

    def reset(self) -> None:
        pass

    def command(self, frame: Any, speed: float) -> tuple[float, float, float]:
        if self.fail:
            raise RuntimeError("weights on fire")
        return (0.05, 0.4, 0.0)


def _bridge(zone: int = 0, fail: bool = False, **config: Any) -> UdacityBridge:
    spec = load_spec(shipped_spec_path("deepguard"))
    return UdacityBridge(
        _Cruise(fail), _Always(zone), Enforcer(compile_spec(spec)), config=BridgeConfig(**config)
    )


FRAME = telemetry_payload(np.zeros((160, 320, 3), np.uint8), speed=1.0)


@pytest.mark.parametrize(("unit", "state"), [("mph", "DISENGAGED"), ("m/s", "L3")])
def test_speed_is_read_in_the_simulators_unit(unit: str, state: str) -> None:
    # 1 mph = 0.45 m/s is below the spec's stop speed (0.5 m/s): stopped, hand-over asked
    bridge = _bridge(zone=4, speed_unit=unit)
    bridge.connect()
    states = [bridge.process(FRAME).decision.state for _ in range(3)]
    assert states[0] == "L3" and states[-1] == state


def test_an_ads_that_raises_is_a_fault_named_in_the_decision() -> None:
    bridge = _bridge(fail=True)
    bridge.connect()
    frame = bridge.process(FRAME)
    assert frame.decision.fault
    assert "ADS raised RuntimeError: weights on fire" in frame.decision.reason
    assert _reply_command(frame.reply) == (0.0, -1.0, 1.0)


def test_an_error_inside_the_bridge_is_still_answered_fail_safe() -> None:
    bridge = _bridge()

    def broken(*args: Any, **kwargs: Any) -> Any:
        raise ZeroDivisionError

    bridge.enforcer.step = broken  # type: ignore[method-assign]
    event, reply = bridge.handle(FRAME)
    assert event == STEER and _reply_command(reply) == (0.0, -1.0, 1.0)
    assert bridge.stats.errors == 1


def test_manual_driving_is_answered_manual_and_leaves_the_guard_alone() -> None:
    bridge = _bridge(zone=4)
    bridge.connect()
    bridge.process(FRAME)
    state, step = bridge.enforcer.state, bridge.enforcer._step
    assert bridge.handle({}) == (MANUAL, {})
    assert (bridge.enforcer.state, bridge.enforcer._step) == (state, step)
    assert bridge.stats.manual == 1 and bridge.stats.frames == 1


def test_a_new_connection_starts_a_new_run() -> None:
    bridge = _bridge(zone=4)
    bridge.connect()
    bridge.process(FRAME)
    assert bridge.enforcer.state != "NOMINAL"
    zero = bridge.connect()
    assert _reply_command(zero) == (0.0, 0.0, 0.0)
    assert bridge.enforcer.state == "NOMINAL" and bridge.stats.runs == 2


def test_the_monitor_and_the_ads_must_expect_the_same_frames(ads_dir, monitor_dir) -> None:
    from deepguard.monitors import Monitor
    from deepguard.testbed.errors import TestbedError

    monitor = Monitor.load(monitor_dir)
    driver = _Cruise()
    driver.frame_shape = (96, 96, 3)
    spec = load_spec(shipped_spec_path("deepguard-calibrated"))
    with pytest.raises(TestbedError, match="expects"):
        UdacityBridge(driver, monitor, Enforcer(compile_spec(spec), bands=monitor.bands))


def test_every_frame_is_a_row_of_the_run_log(rig, unseen: Path) -> None:
    rig.bridge.connect()
    messages = list(recording_payloads(unseen, limit=10))
    messages[3] = {**messages[3], "cte": "1.5000", "lapNumber": "1", "crash": "1"}
    frames = [rig.bridge.process(m) for m in messages]
    rig.bridge.close()
    run = read_run(rig.log_path)  # the header is FIELDS (read_run refuses any other)
    assert len(run["frameId"]) == 10 and len(FIELDS) == len(run)
    assert run["frameId"].tolist() == list(range(10))
    assert run["cte"][3] == 1.5 and run["crashed"][3] == 1 and run["lap"][3] == 1
    edited = [f.decision.command.throttle for f in frames]
    np.testing.assert_allclose(run["edited_throttle"], edited, rtol=1e-5)
    np.testing.assert_allclose(run["throttle"], [f.command[1] for f in frames], rtol=1e-5)
    assert set(run["driver"]) == {"dave2"} and set(run["detector"]) == {"vae"}
