"""Udacity bridge hardening (issue 20, item 8): only ``{}`` is manual driving, and a new
connection says when it discards a latched stop."""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
import pytest

from deepguard.enforcer import Enforcer, compile_spec
from deepguard.specs import Verdict, load_spec, shipped_spec_path
from deepguard.testbed.udacity.bridge import UdacityBridge, latched_state
from deepguard.testbed.udacity.protocol import MANUAL, STEER, is_empty_telemetry
from deepguard.testbed.udacity.replay import telemetry_payload
from deepguard.testbed.udacity.server import UdacityServer

FRAME = telemetry_payload(np.zeros((160, 320, 3), np.uint8), speed=10.0)


class _Always:
    def __init__(self, zone: int) -> None:
        self.zone = zone

    def reset(self) -> None:
        pass

    def step(self, frame: Any) -> Verdict:
        return Verdict(zone=self.zone, score=float(self.zone), error=float(self.zone))


class _Cruise:
    name, frame_shape = "cruise", (160, 320, 3)

    def reset(self) -> None:
        pass

    def command(self, frame: Any, speed: float) -> tuple[float, float, float]:
        return (0.05, 0.4, 0.0)


def _bridge(zone: int = 0) -> UdacityBridge:
    spec = load_spec(shipped_spec_path("deepguard"))
    return UdacityBridge(_Cruise(), _Always(zone), Enforcer(compile_spec(spec)))


@pytest.mark.parametrize("data", [[], "", None], ids=["empty list", "empty string", "no data"])
def test_empty_non_object_telemetry_is_a_recorded_fail_safe_fault(data: object) -> None:
    bridge = _bridge()
    bridge.connect()
    assert not is_empty_telemetry(data)
    frame = bridge.process(data)
    assert frame.event == STEER and frame.decision.fault
    assert float(frame.reply["throttle"]) <= -0.8  # full brake: the fail-safe
    assert bridge.stats.manual == 0 and bridge.stats.faults == 1
    records = [d for d in bridge.enforcer.audit.records if d.fault]
    assert len(records) == 1 and "telemetry" in records[0].reason


def test_only_an_empty_object_is_manual_driving() -> None:
    bridge = _bridge()
    bridge.connect()
    assert bridge.handle({}) == (MANUAL, {})
    assert bridge.stats.manual == 1 and bridge.stats.faults == 0


def test_a_telemetry_event_without_an_argument_is_answered_fail_safe() -> None:
    bridge = _bridge()
    server = UdacityServer(bridge)
    sent: list[tuple[str, dict[str, str]]] = []
    server._emit = lambda event, data, sid: sent.append((event, data))  # type: ignore[method-assign]
    server.active_sid = "sim"
    bridge.connect()
    server._on_telemetry("sim")  # `42["telemetry"]`: the event, no argument
    assert sent[-1][0] == STEER and float(sent[-1][1]["throttle"]) <= -0.8
    assert "no data" in bridge.enforcer.audit.records[-1].reason


def test_a_new_connection_says_it_discards_a_latched_stop(caplog) -> None:
    bridge = _bridge(zone=4)
    bridge.connect()
    assert bridge.process(FRAME).decision.state == "L3"
    assert latched_state(bridge.enforcer) == "L3"
    with caplog.at_level(logging.WARNING, logger="deepguard.udacity"):
        bridge.connect()
    assert bridge.enforcer.state == "NOMINAL" and bridge.stats.latched_discarded == 1
    assert any("discards the latched stop L3" in r.getMessage() for r in caplog.records)
    note = bridge.enforcer.audit.notes[-1]
    assert note["kind"] == "latched_stop_discarded" and note["state"] == "L3"
    assert bridge.stats.summary()["latched_discarded"] == 1


def test_a_new_connection_without_a_latched_stop_notes_nothing(caplog) -> None:
    bridge = _bridge(zone=0)
    bridge.connect()
    bridge.process(FRAME)
    with caplog.at_level(logging.WARNING, logger="deepguard.udacity"):
        bridge.connect()
    assert bridge.stats.latched_discarded == 0 and not bridge.enforcer.audit.notes
    assert not any("latched" in r.getMessage() for r in caplog.records)
