"""The Udacity simulator's Socket.IO messages, as pure functions: telemetry in, ``steer`` out.

The simulator (Udacity's ``self-driving-car-sim`` and the SelfOracle / ThirdEye builds of it)
emits a ``telemetry`` event per frame whose values are *strings*: ``steering_angle``,
``throttle``, ``speed`` (C#'s ``"N4"`` format, e.g. ``"12.3456"``) and ``image`` (the centre
camera, base64 of a JPEG/PNG, 320×160). The SelfOracle / ThirdEye builds add fields
(:data:`EXTRA_FIELDS`: ``brake``, ``cte``, ``lapNumber``, ``crash``, ...): whatever of them is
present is parsed and passed on, nothing of them is required. While a human drives with the
keyboard the simulator sends an empty telemetry ``{}``; the answer is a ``manual`` event
(``[]``, ``""`` or no argument at all is a malformed telemetry, answered fail-safe).

The answer to every other telemetry is one ``steer`` event (:func:`steer_reply`): the simulator
waits for it before it sends the next frame, so a telemetry that cannot be used still gets one
(the enforcer's fail-safe), never silence.

:func:`parse_telemetry` never raises: what it cannot use is listed in ``problems``.

>>> import base64, io
>>> from PIL import Image
>>> buf = io.BytesIO()
>>> Image.new("RGB", (320, 160), (90, 90, 90)).save(buf, format="PNG")
>>> msg = {"steering_angle": "0.0000", "throttle": "0.2000", "speed": "12,5000",
...        "image": base64.b64encode(buf.getvalue()).decode(), "cte": "0.4100"}
>>> tel = parse_telemetry(msg)
>>> tel.frame.shape, tel.speed, tel.extras, tel.problems
((160, 320, 3), 12.5, {'cte': 0.41}, ())
>>> parse_telemetry({"speed": "fast"}).problems
("speed 'fast' is not a number", 'no image')
>>> steer_reply((0.1, 0.0, 0.8))["throttle"]  # a brake is a negative throttle on the wire
'-0.8'
"""

from __future__ import annotations

import base64
import binascii
import io
import math
import re
import warnings
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

__all__ = [
    "EXTRA_FIELDS",
    "FRAME_SHAPE",
    "MANUAL",
    "MAX_IMAGE_CHARS",
    "STEER",
    "Telemetry",
    "decode_image",
    "fail_safe_reply",
    "is_empty_telemetry",
    "parse_number",
    "parse_telemetry",
    "steer_reply",
    "wire_command",
]

#: The event names of the protocol (the simulator listens to ``steer`` and ``manual``).
STEER, MANUAL, TELEMETRY = "steer", "manual", "telemetry"

#: The simulator's camera frame, (height, width, channels).
FRAME_SHAPE: tuple[int, int, int] = (160, 320, 3)

#: Longest ``image`` accepted, in base64 characters (about 3 MB of image; a 320×160 JPEG is
#: 10-20 kB, a PNG about 100 kB). A longer one is refused before it is decoded.
MAX_IMAGE_CHARS = 4_000_000

#: Optional numeric fields of the SelfOracle / ThirdEye simulator builds (parsed when present).
EXTRA_FIELDS: tuple[str, ...] = (
    "brake",
    "cte",
    "lapNumber",
    "currentWayPoint",
    "crash",
    "tot_obes",
    "tot_crashes",
    "distance",
    "sim_time",
    "ang_diff",
)

#: The image formats decoded (PIL's other decoders are never reached by simulator input).
IMAGE_FORMATS = ("JPEG", "PNG", "BMP")

_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d{1,3})?")
_SPACES = str.maketrans("", "", " \u00a0\u202f")
_MAX_NUMBER_CHARS = 64


class Telemetry(NamedTuple):
    """One parsed telemetry message.

    ``frame`` is the decoded centre camera (``FRAME_SHAPE`` uint8 RGB) or ``None``; ``speed``,
    ``steering_angle`` and ``throttle`` are finite floats or ``None``; ``extras`` holds the
    :data:`EXTRA_FIELDS` that were present and numeric; ``problems`` says why the frame cannot
    be guarded as it is (the image and the speed are needed; empty when usable).
    """

    frame: np.ndarray | None
    speed: float | None
    steering_angle: float | None
    throttle: float | None
    extras: dict[str, float]
    problems: tuple[str, ...]


def _short(value: object) -> str:
    text = repr(value) if isinstance(value, str) else f"<{type(value).__name__}>"
    return text if len(text) <= 40 else text[:37] + "..."


def parse_number(value: object) -> float | None:
    """A telemetry number as a finite float, or ``None`` when it is not one. Never raises.

    The simulator formats numbers with C#'s ``"N4"`` in the machine's locale: ``"1,234.5678"``
    (thousands separator), or ``"12,3456"`` / ``"1.234,5678"`` where the decimal mark is a
    comma. The last of ``,`` and ``.`` is the decimal mark; spaces are group separators.

    >>> [parse_number(v) for v in ("12.3456", "1,234.5000", "12,5", "1.234,5", "-0.0100", 3)]
    [12.3456, 1234.5, 12.5, 1234.5, -0.01, 3.0]
    >>> [parse_number(v) for v in ("nan", "1e999", "fast", "", None, True, "1_0")]
    [None, None, None, None, None, None, None]
    """
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        try:
            number = float(value)
        except OverflowError:
            return None
        return number if math.isfinite(number) else None
    if not isinstance(value, str) or len(value) > _MAX_NUMBER_CHARS:
        return None
    text = value.strip().translate(_SPACES)
    if "," in text:
        decimal_comma = text.rfind(",") > text.rfind(".")
        text = text.replace(".", "").replace(",", ".") if decimal_comma else text.replace(",", "")
    if not _NUMBER.fullmatch(text):
        return None
    number = float(text)
    return number if math.isfinite(number) else None


def decode_image(
    text: object,
    shape: tuple[int, int, int] = FRAME_SHAPE,
    max_chars: int = MAX_IMAGE_CHARS,
) -> np.ndarray | str:
    """The base64 ``image`` as an ``shape`` uint8 RGB array, or the reason it is refused.

    Never raises. The size is checked before anything is decoded: a text over ``max_chars``
    is refused unread, and an image whose header gives another width × height is refused
    before its pixels are decompressed.

    >>> decode_image("not base64!")
    'image is not valid base64'
    >>> decode_image(base64.b64encode(b"GIF89a...").decode())
    'image is not a JPEG, PNG or BMP image'
    """
    if not isinstance(text, str):
        return f"image is a {type(text).__name__}, not base64 text"
    if not text:
        return "image is empty"
    if len(text) > max_chars:
        return f"image of {len(text)} base64 characters is over the limit of {max_chars}"
    try:
        data = base64.b64decode(text, validate=True)
    except (binascii.Error, ValueError):
        return "image is not valid base64"
    return _decode_bytes(data, shape)


def _decode_bytes(data: bytes, shape: tuple[int, int, int]) -> np.ndarray | str:
    from PIL import Image, UnidentifiedImageError

    height, width, channels = shape
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(io.BytesIO(data), formats=IMAGE_FORMATS) as img:
                if img.size != (width, height):
                    return f"image is {img.size[0]}x{img.size[1]}, expected {width}x{height}"
                pixels = np.array(img.convert("RGB"), dtype=np.uint8)
    except UnidentifiedImageError:
        return "image is not a JPEG, PNG or BMP image"
    except (Image.DecompressionBombError, Image.DecompressionBombWarning):
        return "image header declares more pixels than PIL's limit (refused undecoded)"
    except Exception as exc:  # noqa: BLE001 - a truncated or corrupt file, a decoder error
        return f"image cannot be decoded ({type(exc).__name__}: {str(exc)[:80]})"
    if pixels.shape != (height, width, 3) or channels != 3:
        return f"image has shape {pixels.shape}, expected {shape}"
    return pixels


def is_empty_telemetry(data: object) -> bool:
    """Whether ``data`` is the empty telemetry of manual driving (answered with ``manual``):
    only an empty object ``{}``, the simulator's message. ``[]``, ``""`` and an event without
    an argument (``None``) are malformed telemetries: faults, answered fail-safe.

    >>> is_empty_telemetry({}), is_empty_telemetry(None), is_empty_telemetry({"speed": "1"})
    (True, False, False)
    >>> is_empty_telemetry([]), is_empty_telemetry("")
    (False, False)
    """
    return isinstance(data, Mapping) and not data


def parse_telemetry(
    data: object,
    shape: tuple[int, int, int] = FRAME_SHAPE,
    max_image_chars: int = MAX_IMAGE_CHARS,
) -> Telemetry:
    """Parse one (non-empty) telemetry message; never raises (see :class:`Telemetry`)."""
    if not isinstance(data, Mapping):
        what = "telemetry has no data" if data is None else f"telemetry is a {type(data).__name__}"
        if isinstance(data, (str, list)) and not data:
            what += f" ({data!r}: only {{}} is the simulator's manual message)"
        return Telemetry(None, None, None, None, {}, (what,))
    problems: list[str] = []
    raw_speed = data.get("speed")
    speed = parse_number(raw_speed)
    if raw_speed is None:
        problems.append("no speed")
    elif speed is None:
        problems.append(f"speed {_short(raw_speed)} is not a number")
    elif speed < 0:
        problems.append(f"speed {speed!r} is negative")
        speed = None
    frame: np.ndarray | None = None
    if data.get("image") is None:
        problems.append("no image")
    else:
        decoded = decode_image(data["image"], shape, max_image_chars)
        if isinstance(decoded, str):
            problems.append(decoded)
        else:
            frame = decoded
    extras = {}
    for name in EXTRA_FIELDS:
        value = parse_number(data.get(name))
        if value is not None:
            extras[name] = value
    return Telemetry(
        frame,
        speed,
        parse_number(data.get("steering_angle")),
        parse_number(data.get("throttle")),
        extras,
        tuple(problems),
    )


def _text(x: float) -> str:
    return repr(float(x))


def wire_command(command: Sequence[float]) -> tuple[float, float, float]:
    """(steering_angle, throttle, brake) as the simulator reads them, from O′ = (steer,
    throttle, brake).

    The simulator's car reads one signed acceleration: a negative ``throttle`` is its foot
    brake (``CarController.Move(steer, accel, footbrake=accel, ...)``), and the builds do not
    read a ``brake`` field. So the throttle on the wire is ``throttle - brake``; ``brake`` is
    sent as well, for builds that read it.

    >>> wire_command((0.1, 0.6, 0.0)), wire_command((0.0, 0.0, 0.8))
    ((0.1, 0.6, 0.0), (0.0, -0.8, 0.8))
    """
    steer, throttle, brake = (float(v) for v in command)
    return steer, throttle - brake, brake


def steer_reply(
    command: Sequence[float],
    *,
    confidence: int = 1,
    loss: float | None = None,
    max_laps: int = 2,
) -> dict[str, str]:
    """The ``steer`` event's data for O′ = (steer, throttle, brake): every value a string.

    ``steering_angle``, ``throttle`` (:func:`wire_command`) and ``brake`` drive the car;
    ``confidence`` (1 nominal, 0 warning, -1 anomalous), ``loss`` (the monitor's score, ``-1``
    when there is none), ``max_laps`` and ``uncertainty`` are the fields the SelfOracle /
    ThirdEye builds parse from every ``steer`` (``int.Parse`` / ``float.Parse``: a missing one
    stops their telemetry loop); the original simulator ignores them.

    >>> steer_reply((0.0, 0.0, 0.0))["steering_angle"], steer_reply((0.2, 0.5, 0.0))["throttle"]
    ('0.0', '0.5')
    """
    steer, throttle, brake = wire_command(command)
    score = -1.0 if loss is None or not math.isfinite(loss) else float(loss)
    return {
        "steering_angle": _text(steer),
        "throttle": _text(throttle),
        "brake": _text(brake),
        "confidence": str(int(confidence)),
        "loss": _text(score),
        "max_laps": str(int(max_laps)),
        "uncertainty": "-1",
    }


def fail_safe_reply(max_laps: int = 2) -> dict[str, str]:
    """The reply when nothing else can be computed: steer 0, full brake (throttle -1).

    >>> fail_safe_reply()["throttle"], fail_safe_reply()["confidence"]
    ('-1.0', '-1')
    """
    return steer_reply((0.0, 0.0, 1.0), confidence=-1, max_laps=max_laps)
