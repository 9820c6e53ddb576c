"""The bridge over the simulator's protocol: a real python-socketio 4.x client (the simulator's
revision, WebSocket only) against a real server on a free port of 127.0.0.1, replaying frames;
malformed telemetry answered fail-safe, logged, the server still up; reconnections; and the
simulator's own handshake (``EIO=4`` in its URL, no Socket.IO CONNECT, client pings)."""

from __future__ import annotations

import base64
import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from deepguard.testbed.udacity.protocol import MANUAL, STEER, wire_command
from deepguard.testbed.udacity.replay import (
    SimulatorReplay,
    recording_payloads,
    replay,
    telemetry_payload,
)
from deepguard.testbed.udacity.synthetic import road_frame


def _command(reply: dict[str, str]) -> tuple[float, float, float]:
    return float(reply["steering_angle"]), float(reply["throttle"]), float(reply["brake"])


def _fail_safe(reply: dict[str, str]) -> bool:
    steer, throttle, brake = _command(reply)
    return steer == 0.0 and throttle <= -0.8 and brake >= 0.8 and reply["confidence"] == "-1"


def test_a_replayed_recording_gets_the_guards_commands(rig, unseen: Path) -> None:
    messages = list(recording_payloads(unseen))
    foggy = [telemetry_payload(road_frame(0.1, 0.0, fog=0.8), speed=20.0) for _ in range(5)]
    with SimulatorReplay(rig.port) as sim:
        replies = [sim.send(m) for m in messages + foggy]
    assert [r.event for r in replies] == [STEER] * len(replies)
    frames = rig.frames
    assert len(frames) == len(replies)
    for reply, frame in zip(replies, frames):  # what the simulator got is O′ on the wire
        assert _command(reply.data) == wire_command(frame.decision.command)
    nominal = [f for f in frames[: len(messages)] if f.decision.edit.is_identity]
    assert len(nominal) >= 0.5 * len(messages)
    assert all(tuple(f.decision.command) == f.command for f in nominal)  # O′ = O
    assert all(_command(r.data)[1] <= -0.8 for r in replies[len(messages) :])  # fog: braked
    seconds = sorted(r.seconds for r in replies)
    print(f"round trip p50 {1e3 * seconds[len(seconds) // 2]:.1f} ms, max {1e3 * seconds[-1]:.1f}")


def _image(width: int, height: int) -> str:
    buf = io.BytesIO()
    Image.new("RGB", (width, height)).save(buf, format="PNG")
    return base64.b64encode(buf.getvalue()).decode()


GOOD = {"speed": "20.0000", "steering_angle": "0.0000", "throttle": "0.3000"}
TEN_MB = base64.b64encode(np.random.default_rng(0).bytes(10_000_000)).decode()

MALFORMED: dict[str, tuple[Any, str]] = {
    "no image": (dict(GOOD), "no image"),
    "bad base64": ({**GOOD, "image": "this is not base64 !"}, "not valid base64"),
    "1x1 image": ({**GOOD, "image": _image(1, 1)}, "1x1, expected 320x160"),
    "non-numeric speed": ({**GOOD, "speed": "fast", "image": _image(320, 160)}, "not a number"),
    "no speed": ({"image": _image(320, 160)}, "no speed"),
    "10 MB image": ({**GOOD, "image": TEN_MB}, "over the limit"),
    "not an object": (["steering_angle", "0.1"], "telemetry is a list"),
}


@pytest.mark.parametrize("case", list(MALFORMED))
def test_malformed_telemetry_is_answered_fail_safe_and_logged(rig, case: str) -> None:
    message, reason = MALFORMED[case]
    good = telemetry_payload(road_frame(0.0, 0.0), speed=20.0)
    with SimulatorReplay(rig.port, timeout=20.0) as sim:
        bad = sim.send(message)
        assert bad.event == STEER and _fail_safe(bad.data)
        after = sim.send(good)  # the server is still up, on the same connection
        assert after.event == STEER
    faults = [r for r in rig.audit_records() if r.get("fault")]
    assert faults and reason in faults[0]["reason"]
    assert rig.bridge.stats.faults >= 1 and rig.bridge.stats.errors == 0
    if case != "10 MB image":  # (sending 14 MB twice is slow, not more telling)
        with SimulatorReplay(rig.port) as sim:  # and for a new connection
            assert _fail_safe(sim.send(message).data)


def test_empty_telemetry_gets_manual(rig) -> None:
    with SimulatorReplay(rig.port) as sim:
        assert sim.send({}).event == MANUAL


def test_a_simulator_that_reconnects_starts_a_new_run(rig) -> None:
    fog = telemetry_payload(road_frame(0.0, 0.0, fog=0.8), speed=20.0)
    clear = telemetry_payload(road_frame(0.0, 0.0), speed=20.0)
    with SimulatorReplay(rig.port) as sim:
        assert all(_command(sim.send(fog).data)[1] <= -0.8 for _ in range(2))  # L3
    with SimulatorReplay(rig.port) as sim:  # the zero command, then a fresh guard
        reply = sim.send(clear)
    assert rig.bridge.stats.runs == 2
    assert rig.frames[-1].decision.state == "NOMINAL"
    assert _command(reply.data) == wire_command(rig.frames[-1].command)


def test_a_new_connection_replaces_an_older_one(rig) -> None:
    clear = telemetry_payload(road_frame(0.0, 0.0), speed=20.0)
    first = SimulatorReplay(rig.port)
    first.connect()
    with SimulatorReplay(rig.port) as second:
        assert second.send(clear).event == STEER
        assert rig.server.replaced == 1
    first.client.disconnect()


def test_the_simulators_own_handshake(rig) -> None:
    """The Unity client: ``EIO=4`` in the URL, WebSocket at once, no CONNECT, its own pings."""
    import websocket

    url = f"ws://127.0.0.1:{rig.port}/socket.io/?EIO=4&transport=websocket"
    ws = websocket.create_connection(url, timeout=10)
    try:
        assert ws.recv().startswith("0{")  # Engine.IO OPEN
        assert ws.recv() == "40"  # Socket.IO CONNECT of the default namespace
        zero = json.loads(ws.recv()[2:])
        assert zero[0] == "steer" and _command(zero[1]) == (0.0, 0.0, 0.0)
        ws.send("2")
        assert ws.recv() == "3"  # the simulator pings, the server answers
        msg = telemetry_payload(road_frame(0.0, 0.0), speed=20.0)
        ws.send("42" + json.dumps(["telemetry", msg]))
        event, data = json.loads(ws.recv()[2:])
        assert event == "steer" and set(data) >= {"steering_angle", "throttle", "max_laps"}
        ws.send('42["telemetry",{}]')
        assert json.loads(ws.recv()[2:]) == ["manual", {}]
        ws.send('42["telemetry",{"speed":"1"},{"speed":"2"}]')  # two arguments: malformed
        event, data = json.loads(ws.recv()[2:])
        assert event == "steer" and _fail_safe(data)
    finally:
        ws.close()


def test_a_message_over_the_transport_limit_closes_only_that_connection(rig) -> None:
    import websocket

    from deepguard.testbed.udacity.server import UdacityServer

    small = UdacityServer(rig.bridge, port=0, max_message_bytes=64 * 1024).start()
    try:
        url = f"ws://127.0.0.1:{small.port}/socket.io/?EIO=4&transport=websocket"
        ws = websocket.create_connection(url, timeout=10)
        for _ in range(3):
            ws.recv()
        ws.send("42" + json.dumps(["telemetry", {"image": "A" * 100_000}]))
        # closed (1009, message too big); a packet already on its way (a ping, a reply to the
        # handshake) may arrive first, so read until the close, but a timeout is a failure
        unexpected = []
        try:
            for _ in range(10):
                unexpected.append(ws.recv())
        except websocket.WebSocketTimeoutException:
            pytest.fail(f"the connection stayed open after an oversized message: {unexpected}")
        except (websocket.WebSocketException, ConnectionError, OSError):
            pass
        else:
            pytest.fail(f"the connection stayed open after an oversized message: {unexpected}")
        result = replay(small.port, [telemetry_payload(road_frame(0, 0), speed=5.0)])
        assert [r.event for r in result.replies] == [STEER]  # the server is up
    finally:
        small.stop()
