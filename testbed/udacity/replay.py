"""The simulator without Unity: a Socket.IO client of the simulator's protocol revision
(python-socketio 4.x over WebSocket, Engine.IO 3) that sends recorded frames as ``telemetry``
and waits for each reply, as the simulator does (``deepguard replay-udacity``).

:func:`recording_payloads` reads a ``driving_log.csv`` folder (the centre camera's files are
sent as recorded, base64 of their bytes); :func:`telemetry_payload` builds one message from a
frame array (a testbed run's frames resized to 320×160, generated frames, ...). Numbers are
strings with four decimals, as the simulator's ``"N4"`` format writes them.

>>> import numpy as np
>>> msg = telemetry_payload(np.zeros((160, 320, 3), np.uint8), speed=12.0, cte=0.5)
>>> msg["speed"], msg["cte"], msg["image"][:4]
('12.0000', '0.5000', '/9j/')
"""

from __future__ import annotations

import base64
import csv
import io
import math
import os
import queue
import time
from collections.abc import Iterable, Iterator
from pathlib import Path, PureWindowsPath
from typing import Any, NamedTuple

import numpy as np

from ..errors import TestbedError
from .protocol import MANUAL, STEER, TELEMETRY
from .server import HOST, import_quietly

__all__ = [
    "Reply",
    "ReplayResult",
    "SimulatorReplay",
    "recording_payloads",
    "replay",
    "telemetry_payload",
]


class Reply(NamedTuple):
    """One answer of the bridge: the event (``steer`` / ``manual``), its data, the round trip."""

    event: str
    data: dict[str, str]
    seconds: float


def _n4(x: float) -> str:
    return f"{float(x):.4f}"


def encode_frame(frame: np.ndarray, fmt: str = "JPEG") -> str:
    """A uint8 RGB frame as the base64 text of a JPEG (or PNG) file, as the simulator sends."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(frame, dtype=np.uint8)).save(buf, format=fmt)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def telemetry_payload(
    frame: np.ndarray | bytes,
    speed: float,
    steering_angle: float = 0.0,
    throttle: float = 0.0,
    fmt: str = "JPEG",
    **extras: float,
) -> dict[str, str]:
    """One ``telemetry`` message: a frame (array, or an image file's bytes) and the numbers."""
    if isinstance(frame, bytes):
        image = base64.b64encode(frame).decode("ascii")
    else:
        image = encode_frame(frame, fmt)
    msg = {
        "steering_angle": _n4(steering_angle),
        "throttle": _n4(throttle),
        "speed": _n4(speed),
        "image": image,
    }
    msg.update({k: _n4(v) for k, v in extras.items()})
    return msg


def _resolve(raw: str, base: Path) -> Path:
    """An image path of a log, else its file name inside ``IMG/`` (logs keep absolute paths)."""
    raw = raw.strip()
    path = Path(raw) if Path(raw).is_absolute() else base / raw
    if path.is_file():
        return path
    name = PureWindowsPath(raw).name if "\\" in raw else Path(raw).name
    return base / "IMG" / name


def recording_payloads(
    folder: str | os.PathLike[str], limit: int | None = None
) -> Iterator[dict[str, str]]:
    """The telemetry of a Udacity recording (``driving_log.csv`` or its folder), in order:
    the centre camera's file bytes, and the row's steering, throttle and speed."""
    log = Path(folder)
    log = log / "driving_log.csv" if log.is_dir() else log
    if not log.is_file():
        raise TestbedError(f"no driving_log.csv at {folder}")
    with open(log, newline="") as fh:
        rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    if rows and "center" in [c.strip().lower() for c in rows[0]]:
        rows = rows[1:]
    for n, row in enumerate(rows):
        if limit is not None and n >= limit:
            return
        try:
            image = _resolve(row[0], log.parent).read_bytes()
            steering, throttle, speed = float(row[3]), float(row[4]), float(row[6])
        except (IndexError, ValueError, OSError) as exc:
            raise TestbedError(f"{log}: row {n + 1}: {exc}") from None
        yield telemetry_payload(image, speed, steering, throttle)


class SimulatorReplay:
    """A client that plays the simulator against a bridge on 127.0.0.1:``port``.

    ``connect()`` returns the bridge's first command (the zero command); ``send(msg)`` emits
    one ``telemetry`` and returns the :class:`Reply` (``TimeoutError`` after ``timeout`` s).
    The connection is a WebSocket from the start, as the simulator's.
    """

    def __init__(self, port: int, timeout: float = 10.0) -> None:
        socketio = import_quietly("socketio")  # without eventlet's deprecation notice

        self.port, self.timeout = port, timeout
        self._replies: queue.Queue[tuple[str, dict[str, str]]] = queue.Queue()
        self.client = socketio.Client(reconnection=False)
        self.client.on(STEER, lambda data=None: self._replies.put((STEER, data)))
        self.client.on(MANUAL, lambda data=None: self._replies.put((MANUAL, data)))

    def connect(self) -> dict[str, str]:
        """Connect; the first ``steer`` the bridge sends (the zero command)."""
        self.client.connect(f"http://{HOST}:{self.port}", transports=["websocket"])
        return self._next(time.perf_counter()).data

    def _next(self, t0: float) -> Reply:
        try:
            event, data = self._replies.get(timeout=self.timeout)
        except queue.Empty:
            raise TimeoutError(f"no reply from the bridge within {self.timeout} s") from None
        return Reply(event, data or {}, time.perf_counter() - t0)

    def send(self, message: Any) -> Reply:
        """One telemetry, one reply (with its round-trip time)."""
        t0 = time.perf_counter()
        self.client.emit(TELEMETRY, message)
        return self._next(t0)

    def disconnect(self) -> None:
        """Close the connection."""
        self.client.disconnect()

    def __enter__(self) -> SimulatorReplay:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.disconnect()


class ReplayResult(NamedTuple):
    """The replies of a replay, in order, and the round trips' p50 / p99 / max (ms)."""

    replies: list[Reply]

    def latency(self) -> dict[str, float]:
        """Round-trip p50 / p99 / max in milliseconds."""
        times = sorted(r.seconds for r in self.replies)
        if not times:
            return {"p50_ms": math.nan, "p99_ms": math.nan, "max_ms": math.nan}
        at = [times[min(len(times) - 1, int(q * len(times)))] for q in (0.5, 0.99)]
        return {"p50_ms": 1e3 * at[0], "p99_ms": 1e3 * at[1], "max_ms": 1e3 * times[-1]}


def replay(
    port: int, messages: Iterable[Any], timeout: float = 10.0, warmup: int = 0
) -> ReplayResult:
    """Connect to the bridge, send ``messages`` one at a time, disconnect; the replies.
    The first ``warmup`` replies are left out of the result (their timing is not steady)."""
    replies = []
    with SimulatorReplay(port, timeout) as sim:
        for n, message in enumerate(messages):
            reply = sim.send(message)
            if n >= warmup:
                replies.append(reply)
    return ReplayResult(replies)
