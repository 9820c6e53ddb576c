"""The guard between the Udacity simulator and its ADS, one telemetry at a time, without sockets.

Per frame (:meth:`UdacityBridge.handle`): the telemetry is parsed
(:func:`~.protocol.parse_telemetry`); the ADS computes O from the camera frame and the speed;
the monitor scores the frame (verdict); the enforcer edits O into O′; O′ is the ``steer`` reply.
A telemetry that cannot be used (no image, bad base64, an image of another size, a speed that
is not a number, ...) is a *fault*: the monitor's verdict is replaced by a fault verdict naming
the problem, the ADS is not asked, and the enforcer answers with its fail-safe (the spec's
``fault_band``). Nothing raises: even an unexpected error inside the bridge is answered with the
fail-safe reply and counted in ``stats.errors``.

Every decision the enforcer records (interventions, state changes, faults) goes to its
:class:`~deepguard.enforcer.AuditLog` (give it one opened with ``AuditLog.open(path)`` for the
durable JSON-lines file); with a :class:`~deepguard.testbed.recording.RunRecorder` every frame
is also a row of the run's CSV (SelfOracle's column names, :data:`~..recording.FIELDS`).

:meth:`connect` starts a new run (ADS, monitor and enforcer reset) and returns the zero command
the simulator gets first; a latched stop still in force is discarded by that reset, and the
bridge says so (a warning, ``stats.latched_discarded``, an audit note ``latched_stop_discarded``).
An empty telemetry ``{}`` (manual driving) is answered ``manual`` and leaves the guard as it is;
``[]``, ``""`` or no argument is a malformed telemetry (a fault, answered fail-safe).

>>> from deepguard.enforcer import Enforcer, compile_spec
>>> from deepguard.specs import Verdict, load_spec, shipped_spec_path
>>> class Calm:  # any monitor: step(frame) -> Verdict, reset()
...     def reset(self): pass
...     def step(self, frame): return Verdict(zone=0, score=0.01, error=0.01)
>>> class Straight:  # any driver: command(frame, speed) -> O, reset()
...     name, frame_shape = "straight", (160, 320, 3)
...     def reset(self): pass
...     def command(self, frame, speed): return (0.0, 0.5, 0.0)
>>> spec = load_spec(shipped_spec_path())
>>> bridge = UdacityBridge(Straight(), Calm(), Enforcer(compile_spec(spec)))
>>> bridge.connect()["throttle"]
'0.0'
>>> bridge.handle({"speed": "3.0", "image": "%%%"})[1]["throttle"]  # bad base64: fail-safe
'-1.0'
>>> bridge.handle({})
('manual', {})
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Literal, NamedTuple

from pydantic import BaseModel, ConfigDict, Field

from deepguard.specs import Verdict

from ..errors import TestbedError
from .protocol import (
    FRAME_SHAPE,
    MANUAL,
    MAX_IMAGE_CHARS,
    STEER,
    Telemetry,
    fail_safe_reply,
    is_empty_telemetry,
    parse_telemetry,
    steer_reply,
)

__all__ = [
    "MPH",
    "BridgeConfig",
    "BridgeStats",
    "Frame",
    "UdacityBridge",
    "fault_line",
    "latched_state",
]

_log = logging.getLogger("deepguard.udacity")

#: Metres per second in one mile per hour (the simulator's speed unit).
MPH = 0.44704
#: Processing times kept for :meth:`BridgeStats.latency`.
KEEP_TIMES = 100_000


class BridgeConfig(BaseModel):
    """Options of the bridge: the reply's ``max_laps``, the image size limit, the simulator's
    speed unit (the enforcer reads m/s), and the track name written to the run log."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    max_laps: int = Field(2, ge=1, description="laps before the SelfOracle build ends the run")
    max_image_chars: int = Field(MAX_IMAGE_CHARS, ge=1)
    speed_unit: Literal["mph", "m/s"] = "mph"
    track: str = ""


@dataclass
class BridgeStats:
    """Counters of a bridge's life (all runs); ``seconds`` are per-frame processing times."""

    frames: int = 0
    manual: int = 0
    faults: int = 0
    interventions: int = 0
    runs: int = 0
    errors: int = 0
    #: latched stops (top level, DISENGAGED) discarded by a new connection's reset
    latched_discarded: int = 0
    seconds: deque[float] = field(default_factory=lambda: deque(maxlen=KEEP_TIMES))

    def latency(self) -> dict[str, float]:
        """p50 / p99 / max of the processing time per frame, in milliseconds."""
        times = sorted(self.seconds)
        if not times:
            return {"p50_ms": math.nan, "p99_ms": math.nan, "max_ms": math.nan}

        def at(q: float) -> float:
            return 1000.0 * times[min(len(times) - 1, int(q * len(times)))]

        return {"p50_ms": at(0.5), "p99_ms": at(0.99), "max_ms": 1000.0 * times[-1]}

    def summary(self) -> dict[str, Any]:
        """The counters and the latency as one JSON-ready dict."""
        counters = {k: getattr(self, k) for k in ("frames", "manual", "faults", "interventions")}
        return {
            **counters,
            "runs": self.runs,
            "errors": self.errors,
            "latched_discarded": self.latched_discarded,
            **self.latency(),
        }


class Frame(NamedTuple):
    """What the bridge made of one telemetry: the reply and how it came about."""

    event: str
    reply: dict[str, str]
    telemetry: Telemetry | None
    verdict: Any
    command: Any
    decision: Any


def _frame_shape(driver: Any, monitor: Any) -> tuple[int, int, int]:
    """The camera shape both the ADS and the monitor expect (``TestbedError`` if they differ)."""
    shape = tuple(getattr(driver, "frame_shape", FRAME_SHAPE))
    pre = getattr(getattr(monitor, "detector", None), "preprocessing", None)
    if pre is not None and tuple(pre.input_shape) != shape:
        raise TestbedError(
            f"the monitor expects {tuple(pre.input_shape)} frames, the ADS {shape}: "
            "train both on the simulator's frames"
        )
    return shape  # type: ignore[return-value]


def latched_state(enforcer: Any) -> str | None:
    """The name of the latched stop ``enforcer`` holds (its top level, or ``disengaged``
    mode), or ``None``; an enforcer without an automaton is never latched.

    >>> from deepguard.enforcer import Enforcer, compile_spec
    >>> from deepguard.specs import Verdict, load_spec, shipped_spec_path
    >>> guard = Enforcer(compile_spec(load_spec(shipped_spec_path())))
    >>> latched_state(guard) is None
    True
    >>> _ = guard.step(Verdict(zone=4, score=1.0, error=1.0), (0.0, 0.5, 0.0), 10.0)
    >>> latched_state(guard)
    'L3'
    """
    automaton = getattr(enforcer, "automaton", None)
    if automaton is None:
        return None
    top = len(automaton.spec.levels)
    if enforcer.mode == "disengaged" or (top and enforcer.level == top):
        return str(enforcer.state)
    return None


def _confidence(decision: Any) -> int:
    """SelfOracle's confidence field: 1 nominal, 0 level 1 (warning), -1 above or a fault."""
    if decision.fault or decision.level >= 2:
        return -1
    return 0 if decision.level == 1 else 1


def fault_line(frame_id: int, decision: Any, verdict: Any = None) -> str:
    """What a faulted frame was and how the guard answered it, in words: the telemetry's (or
    the monitor's) own problem, not the enforcer's note on the command the ADS never gave.

    >>> from deepguard.enforcer import Enforcer, compile_spec
    >>> from deepguard.specs import Verdict, load_spec, shipped_spec_path
    >>> enforcer = Enforcer(compile_spec(load_spec(shipped_spec_path())))
    >>> verdict = Verdict.faulted("telemetry: image is not valid base64")
    >>> line = fault_line(7, enforcer.step(verdict, None, 3.0), verdict)
    >>> for part in line.split(": answered "):
    ...     print(part)
    frame 7: faulted telemetry (image is not valid base64)
    fail-safe, L3 (throttle<=0, brake>=0.8, warning)
    """
    why = str(getattr(verdict, "reason", "") or decision.reason)
    what = "faulted telemetry" if why.startswith("telemetry: ") else "fault"
    why = why.removeprefix("telemetry: ")
    answer = f"{decision.state} ({decision.edit.describe()})"
    return f"frame {frame_id}: {what} ({why[:200]}): answered fail-safe, {answer}"


class UdacityBridge:
    """ADS → monitor → enforcer for the simulator's telemetry (module doc); never raises.

    ``driver`` has ``command(frame, speed) -> (steer, throttle, brake)``, ``reset()`` and
    ``name`` (a :class:`~.driver.UdacityDriver`); ``monitor`` has ``step(frame) -> Verdict``
    and ``reset()`` (a :class:`~deepguard.monitors.Monitor`); ``enforcer`` is an
    :class:`~deepguard.enforcer.Enforcer`; ``recorder`` an optional
    :class:`~deepguard.testbed.recording.RunRecorder`.
    """

    def __init__(
        self,
        driver: Any,
        monitor: Any,
        enforcer: Any,
        *,
        recorder: Any = None,
        config: BridgeConfig | None = None,
    ) -> None:
        self.driver, self.monitor, self.enforcer = driver, monitor, enforcer
        self.recorder = recorder
        self.config = config or BridgeConfig()
        self.frame_shape = _frame_shape(driver, monitor)
        self.stats = BridgeStats()
        self.frame_id = 0
        self._speed_scale = MPH if self.config.speed_unit == "mph" else 1.0
        self._run_frames = 0

    # ------------------------------------------------------------------ connection
    def connect(self) -> dict[str, str]:
        """A new simulator connection: start a new run; the zero command to send it. A latched
        stop (the top level or DISENGAGED) still in force is discarded: logged as a warning,
        counted in ``stats.latched_discarded`` and noted in the audit log."""
        self._discard_latched()
        for part in (self.driver, self.monitor, self.enforcer):
            try:
                part.reset()
            except Exception as exc:  # noqa: BLE001 - a custom part; the guard still runs
                self.stats.errors += 1
                _log.error("reset of %s failed: %s", type(part).__name__, exc)
        self.stats.runs += 1
        self._run_frames = 0
        return steer_reply((0.0, 0.0, 0.0), max_laps=self.config.max_laps)

    def _discard_latched(self) -> None:
        """Say that the reset of :meth:`connect` discards a latched stop; never raises."""
        try:
            state = latched_state(self.enforcer)
            if state is None:
                return
            self.stats.latched_discarded += 1
            _log.warning(
                "a new simulator connection discards the latched stop %s (level %s) of run %d: "
                "the guard starts again at NOMINAL",
                state,
                self.enforcer.level,
                self.stats.runs,
            )
            audit = getattr(self.enforcer, "audit", None)
            if audit is not None:
                audit.note(
                    "latched_stop_discarded",
                    state=state,
                    level=self.enforcer.level,
                    run=self.stats.runs,
                    frames=self._run_frames,
                    reason="a new simulator connection started a new run",
                )
        except Exception as exc:  # noqa: BLE001 - a custom enforcer; the reset goes on
            self.stats.errors += 1
            _log.error("checking for a latched stop failed: %s", exc)

    # ------------------------------------------------------------------ per frame
    def handle(self, data: object) -> tuple[str, dict[str, str]]:
        """(event, data) answering one telemetry: ``("steer", ...)`` or ``("manual", {})``."""
        frame = self.process(data)
        return frame.event, frame.reply

    def process(self, data: object) -> Frame:
        """:meth:`handle` with the details (telemetry, verdict, O, the enforcer's decision)."""
        t0 = time.perf_counter()
        if is_empty_telemetry(data):
            self.stats.manual += 1
            return Frame(MANUAL, {}, None, None, None, None)
        try:
            frame = self._guard(data)
        except Exception as exc:  # noqa: BLE001 - the simulator must get an answer
            self.stats.errors += 1
            _log.exception("bridge error on frame %d: %s (answered fail-safe)", self.frame_id, exc)
            frame = Frame(STEER, fail_safe_reply(self.config.max_laps), None, None, None, None)
        self.stats.seconds.append(time.perf_counter() - t0)
        return frame

    def _assess(self, tel: Telemetry) -> tuple[Any, Any]:
        """(verdict, O) of a parsed telemetry; a fault verdict naming what was wrong."""
        problems = list(tel.problems)
        verdict: Any = None
        command: Any = None
        if tel.frame is not None:
            try:
                verdict = self.monitor.step(tel.frame)
            except Exception as exc:  # noqa: BLE001 - a custom monitor
                problems.append(f"monitor raised {type(exc).__name__}: {exc}")
            if tel.speed is not None:
                try:
                    command = self.driver.command(tel.frame, tel.speed)
                except Exception as exc:  # noqa: BLE001
                    problems.append(f"ADS raised {type(exc).__name__}: {exc}")
        if problems:
            verdict = Verdict.faulted("telemetry: " + "; ".join(problems))
        return verdict, command

    def _guard(self, data: object) -> Frame:
        tel = parse_telemetry(data, self.frame_shape, self.config.max_image_chars)
        verdict, command = self._assess(tel)
        speed = None if tel.speed is None else tel.speed * self._speed_scale
        decision = self.enforcer.step(verdict, command, speed)
        loss = getattr(verdict, "score", None)
        reply = steer_reply(
            decision.command,
            confidence=_confidence(decision),
            loss=loss,
            max_laps=self.config.max_laps,
        )
        self._count(decision, verdict)
        if self.recorder is not None:
            self.recorder.write(**self._row(tel, verdict, command, decision))
        self.frame_id += 1
        self._run_frames += 1
        return Frame(STEER, reply, tel, verdict, command, decision)

    def _count(self, decision: Any, verdict: Any = None) -> None:
        stats = self.stats
        stats.frames += 1
        stats.interventions += int(decision.intervened)
        if decision.fault:
            stats.faults += 1
            if stats.faults <= 20 or stats.faults % 500 == 0:
                line = fault_line(self.frame_id, decision, verdict)
                _log.warning("%s [%d faults so far]", line, stats.faults)

    def _row(self, tel: Telemetry, verdict: Any, command: Any, decision: Any) -> dict[str, Any]:
        """The run-log row of a frame (columns: :data:`~deepguard.testbed.recording.FIELDS`)."""
        nan = math.nan
        o = tuple(command) if command is not None else (nan, nan, nan)
        extras = tel.extras
        crashed: Any = bool(extras["crash"]) if "crash" in extras else ""
        return {
            "frameId": self.frame_id,
            "lap": int(extras["lapNumber"]) if "lapNumber" in extras else "",
            "loss": float(getattr(verdict, "error", nan)),
            "score": float(getattr(verdict, "score", nan)),
            "band": decision.band,
            "steering": float(o[0]),
            "throttle": float(o[1]),
            "brake": float(o[2]),
            "speed": nan if tel.speed is None else tel.speed,
            "cte": extras.get("cte", nan),
            "crashed": crashed,
            "misbehaviour": crashed,
            "restart": self._run_frames == 0 and self.stats.runs > 1,
            "level": decision.level,
            "state": decision.state,
            "mode": decision.mode,
            "warning": decision.warning,
            "handover": decision.handover,
            "intervened": decision.intervened,
            "edited_steering": decision.command.steer,
            "edited_throttle": decision.command.throttle,
            "edited_brake": decision.command.brake,
            "driver": getattr(self.driver, "name", ""),
        }

    def close(self) -> None:
        """Close the run log (the audit log belongs to whoever opened it)."""
        if self.recorder is not None:
            self.recorder.close()
