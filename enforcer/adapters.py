"""Loop adapters: plug the guard (monitors + enforcer) into any control loop.

``Guard(monitors, enforcer)`` serves hand-written loops (the testbed's ``drive`` steps one);
:class:`deepguard.enforcer.gym.GuardedEnv` wraps it for gymnasium (it scores each observation,
edits the agent's action O → O′ before the environment sees it, and reports under one
``info[INFO_KEY]`` key). This module loads neither numpy nor gymnasium, so the guard runs in a
minimal process.

>>> from deepguard.enforcer import Enforcer, compile_spec
>>> from deepguard.specs import Verdict, load_spec, shipped_spec_path
>>> class FoggyMonitor:  # any object with step(frame) -> Verdict and reset()
...     def reset(self): pass
...     def step(self, frame): return Verdict(zone=4, score=1.0, error=1.0)  # B3
>>> spec = load_spec(shipped_spec_path())
>>> guard = Guard(FoggyMonitor(), Enforcer(compile_spec(spec)))
>>> out = guard.step(frame=None, command=(0.0, 1.0, 0.0), speed=10.0)
>>> out.command.throttle, out.decision.level
(0.0, 3)

A guard of several signals takes ``{signal name: monitor}``. Each step the loop hands the guard
what the car produced — the camera frame and the vehicle reading (localization, odometry, the
ADS's own uncertainty) — and the guard asks every monitor: a plain monitor reads the frame, one
wrapped in :class:`OnReading` reads the vehicle reading:

>>> from pathlib import Path
>>> class Novelty:
...     def reset(self): pass
...     def step(self, frame): return 0.01  # a raw score, bisected by the signal's cuts
>>> two = compile_spec(load_spec(Path("examples/specs/v2-two-signals.yaml")))
>>> monitors = {"novelty": Novelty(), "uncertainty": OnReading(field="uncertainty")}
>>> guard = Guard(monitors, Enforcer(two))
>>> guard.step(None, (0.1, 0.7, 0.0), 8.0, reading={"uncertainty": 0.1}).command
Command(steer=0.1, throttle=0.7, brake=0.0)
>>> out = guard.step(None, (0.1, 0.7, 0.0), 8.0)  # no reading: that signal's fault
>>> out.decision.state, out.decision.fault, "no vehicle reading" in out.decision.reason
('stop', True, True)
"""

from __future__ import annotations

import operator
from collections.abc import Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TYPE_CHECKING, Any, NamedTuple

from deepguard.specs import Verdict

from .errors import EnforcerError

if TYPE_CHECKING:
    from .edits import Command
    from .runtime import Decision, Enforcer

#: The key of the guard's report in a gymnasium ``info`` dict.
INFO_KEY = "deepguard"


class GuardOutput(NamedTuple):
    """What one guarded step gave: the verdict (for a multi-signal guard a mapping signal →
    verdict, every signal's), the enforcer's decision and O′."""

    verdict: Any
    decision: Decision
    command: Command


class OnReading:
    """A guard monitor that reads the step's vehicle reading, not the camera frame.

    ``OnReading(monitor)`` gives ``monitor.step(reading)`` (e.g. a
    :class:`~deepguard.monitors.signals.SignalMonitor` of a vehicle stage);
    ``OnReading(field="drift")`` gives the reading's ``drift`` (an item of a mapping, else an
    attribute) as the signal's value. A reading without it raises, which the guard records as
    that signal's fault.

    >>> OnReading(field="drift").step({"drift": 0.4})
    0.4
    """

    def __init__(self, monitor: Any = None, *, field: str | None = None) -> None:
        if (monitor is None) == (field is None):
            raise EnforcerError("OnReading takes a monitor or a field, not both or neither")
        self.monitor, self.field = monitor, field

    @property
    def bands(self) -> Any:
        """The wrapped monitor's bands (``None`` for a field)."""
        return getattr(self.monitor, "bands", None)

    def reset(self) -> None:
        """Reset the wrapped monitor."""
        if self.monitor is not None:
            self.monitor.reset()

    def step(self, reading: Any) -> Any:
        """The signal's verdict (or value) on ``reading``."""
        if self.monitor is not None:
            return self.monitor.step(reading)
        if reading is None:
            raise EnforcerError("no vehicle reading this step")
        if isinstance(reading, Mapping):
            if self.field not in reading:
                raise EnforcerError(f"the reading has no {self.field!r}")
            return reading[self.field]
        return operator.attrgetter(str(self.field))(reading)


def _score(monitor: Any, value: Any) -> Any:
    """``monitor.step(value)``; an exception is a faulted verdict, never a crash."""
    try:
        return monitor.step(value)
    except Exception as exc:  # noqa: BLE001 - a failing monitor must not stop the car
        return Verdict.faulted(f"monitor raised {type(exc).__name__}: {exc}")


def require_proof(enforcer: Any, allow_unproved: bool, where: str) -> None:
    """Refuse ``enforcer`` unless its automaton was proved (:func:`deepguard.proofs.prove`):
    :class:`~deepguard.enforcer.EnforcerError` naming why, or — with ``allow_unproved`` — a
    :class:`~deepguard.specs.DeepGuardWarning` and an ``unproved`` note in its audit log.

    >>> from deepguard.enforcer import Enforcer, compile_spec
    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> try:
    ...     require_proof(Enforcer(compile_spec(load_spec(shipped_spec_path()))), False, "here")
    ... except EnforcerError as err:
    ...     print(str(err).split(":")[0])
    here runs proved guards only
    """
    automaton = getattr(enforcer, "automaton", None)
    status = getattr(automaton, "proof_status", None)
    proved, why = status() if callable(status) else (False, "it has no compiled automaton")
    if proved:
        return
    name = getattr(getattr(automaton, "spec", None), "name", "?")
    text = f"{where} runs proved guards only: guard {name!r} {why}"
    if not allow_unproved:
        raise EnforcerError(f"{text} (pass allow_unproved=True to run it anyway)")
    import warnings

    from deepguard.specs import DeepGuardWarning

    warnings.warn(f"{text}; running it because allow_unproved=True", DeepGuardWarning, 2)
    audit = getattr(enforcer, "audit", None)
    if hasattr(audit, "note"):
        audit.note("unproved", spec=name, why=why, where=where)


def require_frame_rate(enforcer: Any, env: Any, where: str) -> None:
    """Refuse to run ``enforcer`` in ``env`` when the environment declares a frame rate
    (``env.metadata["render_fps"]``) other than the spec's ``timing.fps``: the proved dwell
    and recovery times (``dwell_floor``) are in steps of ``1 / fps`` seconds, and would not
    hold at another rate.

    >>> from deepguard.enforcer import Enforcer, compile_spec
    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> class Env:
    ...     metadata = {"render_fps": 25}
    >>> paper = Enforcer(compile_spec(load_spec(shipped_spec_path())))  # timing.fps: 50
    >>> try:
    ...     require_frame_rate(paper, Env(), "here")
    ... except EnforcerError as err:
    ...     print(str(err).split(":")[0])
    here runs a guard at the frame rate it was proved for
    """
    spec = getattr(getattr(enforcer, "automaton", None), "spec", None)
    declared = getattr(getattr(spec, "timing", None), "fps", None)
    metadata = getattr(env, "metadata", None)
    actual = metadata.get("render_fps") if isinstance(metadata, dict) else None
    if declared is None or isinstance(actual, bool) or not isinstance(actual, int | float):
        return
    if abs(float(actual) - float(declared)) > 1e-6 * max(1.0, float(declared)):
        raise EnforcerError(
            f"{where} runs a guard at the frame rate it was proved for: guard {spec.name!r} "
            f"declares timing.fps {declared:g} but the environment runs at {actual:g} fps, so "
            "its dwell and recovery times would last "
            f"{declared / actual:.3g}x as long as proved; set timing.fps: {actual:g} in the spec"
        )


def enforcer_signal_names(enforcer: Any) -> tuple[str, ...]:
    """The signals ``enforcer``'s automaton reads (``()`` for an enforcer-like object without
    an automaton, whose monitors' names are then not checked).

    >>> from deepguard.enforcer import Enforcer, compile_spec
    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> enforcer_signal_names(Enforcer(compile_spec(load_spec(shipped_spec_path()))))
    ('novelty',)
    """
    return tuple(getattr(getattr(enforcer, "automaton", None), "signals", ()) or ())


class Guard:
    """Monitors + enforcer for any loop: ``step(frame, command, speed, human, reading)`` → O′.

    ``monitor`` is one monitor (any object with ``step(frame)`` returning a verdict, a score or
    a mapping signal → verdict; and ``reset()``) or a mapping ``{signal name: monitor}`` in
    which a monitor wrapped in :class:`OnReading` reads the step's vehicle ``reading`` and
    every other one the ``frame``. Every signal comes from
    its one monitor, so no signal can be given twice. A monitor that raises is a fault *of its
    signal* (the spec's fail-safe), never a crash; a signal no monitor gives is a fault of that
    signal (``missing``); a ``reading`` that is a faulted :class:`~deepguard.specs.Verdict`
    (its source failed) faults every signal read from it. A mapping naming a signal the spec
    does not have raises :class:`~deepguard.enforcer.EnforcerError` here, at construction.

    ``human`` is the driver event: ``"takeover"`` when the human takes over after a hand-over
    request, ``"reengage"`` to give control back to the ADS, else ``"none"``.
    """

    def __init__(self, monitor: Any, enforcer: Enforcer) -> None:
        self.monitor, self.enforcer = monitor, enforcer
        self.signal_names = enforcer_signal_names(enforcer)
        self._frame: tuple[tuple[str, Any], ...] | None = None
        self._reading: tuple[tuple[str, Any], ...] = ()
        self._pool: ThreadPoolExecutor | None = None
        if isinstance(monitor, Mapping):
            self._check_names(monitor)
            self._frame = tuple((n, m) for n, m in monitor.items() if not _on_reading(m))
            self._reading = tuple((n, m) for n, m in monitor.items() if _on_reading(m))

    def _check_names(self, monitors: Mapping[str, Any]) -> None:
        unknown = [name for name in monitors if name not in self.signal_names]
        if unknown and self.signal_names:
            raise EnforcerError(
                f"monitors for unknown signal(s) {unknown}; "
                f"the spec's signals: {', '.join(self.signal_names)}"
            )

    @property
    def monitors(self) -> dict[str, Any]:
        """Every monitor by signal name (``{}`` for a guard of one monitor)."""
        return dict((*(self._frame or ()), *self._reading))

    @property
    def reading_signals(self) -> tuple[str, ...]:
        """The signals whose monitors read the vehicle reading (:class:`OnReading`)."""
        return tuple(name for name, _ in self._reading)

    def reset(self) -> None:
        """Start a new run (every monitor and the enforcer)."""
        if self._frame is None:
            self.monitor.reset()
        for _, monitor in (*(self._frame or ()), *self._reading):
            monitor.reset()
        self.enforcer.reset()

    def step(
        self, frame: Any, command: Any, speed: float, human: str = "none", reading: Any = None
    ) -> GuardOutput:
        """Score ``frame`` and ``reading`` with the monitors, edit ``command`` (steer, throttle,
        brake)."""
        return self.decide(self.score(frame), command, speed, human=human, reading=reading)

    def score(self, frame: Any) -> Any:
        """The frame monitors' verdict(s) on ``frame`` (never raises: a raising monitor is a
        fault)."""
        if self._frame is None:
            return _score(self.monitor, frame)
        return {name: _score(monitor, frame) for name, monitor in self._frame}

    def score_async(self, frame: Any) -> Future[Any]:
        """:meth:`score` on a worker thread of its own, so that the ADS can compute O meanwhile.

        Torch and numpy release the GIL, so on two cores the monitor's forward pass and the
        ADS's run side by side; pass ``future.result()`` to :meth:`decide` with the reading.
        The monitors are stepped in the order of the calls, one frame at a time, so the
        verdicts are the same as :meth:`step`'s. Call at most one ``score_async`` per
        :meth:`decide`.

        >>> from deepguard.enforcer import Enforcer, compile_spec
        >>> from deepguard.specs import Verdict, load_spec, shipped_spec_path
        >>> class Calm:
        ...     def reset(self): pass
        ...     def step(self, frame): return Verdict(zone=0, score=0.0, error=0.0)
        >>> spec = load_spec(shipped_spec_path())
        >>> guard = Guard(Calm(), Enforcer(compile_spec(spec)))
        >>> pending = guard.score_async(frame=None)      # the ADS computes O meanwhile
        >>> guard.decide(pending.result(), (0.1, 0.5, 0.0), speed=12.0).command.throttle
        0.5
        >>> guard.close()
        """
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="deepguard-score")
        return self._pool.submit(self.score, frame)

    def decide(
        self,
        verdict: Any,
        command: Any,
        speed: float,
        human: str = "none",
        reading: Any = None,
    ) -> GuardOutput:
        """The rest of :meth:`step` given the frame monitors' ``verdict``: the monitors of
        :class:`OnReading` score ``reading``, the enforcer edits O."""
        if self._reading and isinstance(verdict, Mapping):  # else: every signal faults
            verdict = {**verdict, **self.score_reading(reading)}
        decision = self.enforcer.step(verdict, command, speed, human=human)
        return GuardOutput(verdict, decision, decision.command)

    def score_reading(self, reading: Any) -> dict[str, Any]:
        """The verdicts of the monitors that read the vehicle reading (never raises)."""
        if isinstance(reading, Verdict) and reading.fault:
            return {name: Verdict.faulted(str(reading.reason)) for name, _ in self._reading}
        return {name: _score(monitor, reading) for name, monitor in self._reading}

    def close(self) -> None:
        """Stop the scoring thread of :meth:`score_async` (a new one starts when needed)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None


def _on_reading(monitor: Any) -> bool:
    return isinstance(monitor, OnReading)
