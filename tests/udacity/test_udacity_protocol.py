"""The simulator's messages: numbers as the simulator writes them, images, replies; the parser
never raises, whatever a telemetry holds."""

from __future__ import annotations

import base64
import io
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from PIL import Image

from deepguard.testbed.udacity.protocol import (
    EXTRA_FIELDS,
    FRAME_SHAPE,
    decode_image,
    parse_number,
    parse_telemetry,
    steer_reply,
    wire_command,
)

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


def _n4(x: float, locale: str) -> str:
    """C#'s ``x.ToString("N4")`` in an English or a German locale."""
    text = f"{x:,.4f}"
    if locale == "de":
        text = text.replace(",", "_").replace(".", ",").replace("_", ".")
    return text


@given(finite, st.sampled_from(["en", "de"]))
def test_numbers_in_the_simulators_format_parse_back(x: float, locale: str) -> None:
    assert parse_number(_n4(x, locale)) == pytest.approx(round(x, 4), abs=1e-9)


@given(st.one_of(st.text(max_size=80), st.binary(max_size=20), st.none(), st.booleans()))
def test_parse_number_gives_a_finite_float_or_none(value: object) -> None:
    number = parse_number(value)
    assert number is None or (isinstance(number, float) and math.isfinite(number))


def _png(width: int, height: int, mode: str = "RGB") -> str:
    buf = io.BytesIO()
    Image.new(mode, (width, height)).save(buf, format="PNG")
    return base64.b64encode(buf.getvalue()).decode()


def _truncated_png() -> str:
    """A 320x160 PNG cut in half: its header is right, its pixels are missing."""
    buf = io.BytesIO()
    noise = np.random.default_rng(0).integers(0, 255, (160, 320, 3), dtype=np.uint8)
    Image.fromarray(noise).save(buf, format="PNG")
    data = buf.getvalue()
    return base64.b64encode(data[: len(data) // 2]).decode()


def test_an_image_of_the_simulators_size_decodes_to_rgb() -> None:
    frame = decode_image(_png(320, 160))
    assert isinstance(frame, np.ndarray)
    assert frame.shape == FRAME_SHAPE and frame.dtype == np.uint8
    gray = decode_image(_png(320, 160, mode="L"))  # another colour mode is converted
    assert isinstance(gray, np.ndarray) and gray.shape == FRAME_SHAPE


@pytest.mark.parametrize(
    ("image", "reason"),
    [
        ("", "empty"),
        ("@@not base64@@", "not valid base64"),
        (_png(1, 1), "1x1, expected 320x160"),
        (_truncated_png(), "cannot be decoded"),
        (base64.b64encode(b"plain text").decode(), "not a JPEG, PNG or BMP"),
        (12345, "not base64 text"),
    ],
)
def test_unusable_images_are_refused_with_a_reason(image: object, reason: str) -> None:
    refused = decode_image(image)
    assert isinstance(refused, str) and reason in refused


def test_an_oversized_image_is_refused_unread() -> None:
    text = "A" * 1001
    assert "over the limit of 1000" in str(decode_image(text, max_chars=1000))


def _png_header(width: int, height: int) -> str:
    """A PNG that declares ``width`` x ``height`` pixels and holds none of them."""
    import struct
    import zlib

    def chunk(kind: bytes, body: bytes) -> bytes:
        crc = zlib.crc32(kind + body)
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", crc)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    data = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IEND", b"")
    return base64.b64encode(data).decode()


@pytest.mark.parametrize(("size", "reason"), [(640, "640x640"), (30000, "PIL's limit")])
def test_a_large_image_header_is_refused_before_its_pixels_are_decoded(size, reason) -> None:
    # a decompression bomb costs nothing to refuse: only its header is read
    assert reason in str(decode_image(_png_header(size, size)))


telemetry_values = st.one_of(
    st.text(max_size=30), st.integers(), st.floats(), st.none(), st.booleans(), st.lists(st.none())
)


@given(
    st.dictionaries(
        st.sampled_from(["speed", "image", "steering_angle", "throttle", *EXTRA_FIELDS]),
        telemetry_values,
    )
)
def test_parse_telemetry_never_raises_and_names_what_is_missing(data: dict) -> None:
    tel = parse_telemetry(data)
    assert (tel.frame is None) == any("image" in p for p in tel.problems)
    if tel.speed is None:
        assert any("speed" in p for p in tel.problems)
    assert all(math.isfinite(v) for v in tel.extras.values())


@pytest.mark.parametrize("data", ["a string", ["telemetry"], 42])
def test_a_telemetry_that_is_not_an_object_is_a_problem(data: object) -> None:
    assert parse_telemetry(data).problems


def test_extras_present_are_passed_through_and_none_required() -> None:
    base = {"speed": "10.0000", "image": _png(320, 160)}
    assert parse_telemetry(base).problems == ()
    tel = parse_telemetry({**base, "cte": "1.2500", "lapNumber": "2", "crash": "0", "x": "?"})
    assert tel.extras == {"cte": 1.25, "lapNumber": 2.0, "crash": 0.0}


commands = st.tuples(st.floats(-1, 1), st.floats(0, 1), st.floats(0, 1))


@given(commands, st.integers(-1, 1), st.one_of(st.none(), st.floats()))
def test_every_reply_value_is_a_string_the_simulator_parses(cmd, confidence, loss) -> None:
    reply = steer_reply(cmd, confidence=confidence, loss=loss, max_laps=3)
    assert {"steering_angle", "throttle", "brake", "confidence", "loss", "max_laps"} <= set(reply)
    assert all(isinstance(v, str) for v in reply.values())
    for key in ("steering_angle", "throttle", "brake", "loss"):
        assert math.isfinite(float(reply[key]))  # C#'s float.Parse reads Python's repr
    assert int(reply["confidence"]) == confidence and int(reply["max_laps"]) == 3


@given(commands)
def test_the_wire_throttle_is_throttle_minus_brake_and_round_trips(cmd) -> None:
    steer, throttle, brake = wire_command(cmd)
    assert (steer, throttle, brake) == (cmd[0], cmd[1] - cmd[2], cmd[2])
    reply = steer_reply(cmd)
    assert float(reply["steering_angle"]) == cmd[0]
    assert float(reply["throttle"]) == cmd[1] - cmd[2]
