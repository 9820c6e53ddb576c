"""Loop adapters: plug the guard (monitors + enforcer) into any control loop.

``Guard(monitor, enforcer)`` serves hand-written loops (the testbed's ``drive`` steps one);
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
>>> guard = Guard(FoggyMonitor(), Enforcer(compile_spec(spec), bands=spec.bands.resolve()))
>>> out = guard.step(frame=None, command=(0.0, 1.0, 0.0), speed=10.0)
>>> out.command.throttle, out.decision.level
(0.0, 3)

A v2 (multi-signal) guard takes ``{signal name: monitor}``; values that are not computed from
the frame (vehicle state, the ADS's own uncertainty) come with each step as ``signals``:

>>> from pathlib import Path
>>> class Novelty:
...     def reset(self): pass
...     def step(self, frame): return 0.01  # a raw score, bisected by the signal's cuts
>>> two = compile_spec(load_spec(Path("examples/specs/v2-two-signals.yaml")))
>>> guard = Guard({"novelty": Novelty()}, Enforcer(two))
>>> guard.step(None, (0.1, 0.7, 0.0), 8.0, signals={"uncertainty": 0.1}).command
Command(steer=0.1, throttle=0.7, brake=0.0)
>>> out = guard.step(None, (0.1, 0.7, 0.0), 8.0)  # no uncertainty: that signal's fault
>>> out.decision.state, out.decision.fault, out.decision.reason.endswith("missing]")
('stop', True, True)
"""

from __future__ import annotations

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


class GuardStep(NamedTuple):
    """One guarded step: the verdict (a mapping signal → verdict for a multi-signal guard), the
    enforcer's decision and O′."""

    verdict: Any
    decision: Decision
    command: Command


def _score(monitor: Any, frame: Any) -> Any:
    """``monitor.step(frame)``; an exception is a faulted verdict, never a crash."""
    try:
        return monitor.step(frame)
    except Exception as exc:  # noqa: BLE001 - a failing monitor must not stop the car
        return Verdict.faulted(f"monitor raised {type(exc).__name__}: {exc}")


class Guard:
    """Monitors + enforcer for any loop: ``step(frame, command, speed, human, signals)`` → O′.

    ``monitor`` is one monitor (any object with ``step(frame)`` returning a verdict, a score or,
    for a v2 spec, a mapping signal → verdict; and ``reset()``) or, for a v2 enforcer, a
    mapping ``{signal name: monitor}``: each monitor gives its signal's verdict and the enforcer
    gets the mapping. A monitor that raises is a fault *of its signal* (the spec's fail-safe),
    never a crash. A mapping naming a signal the spec does not have, or given to a v1 enforcer,
    raises :class:`~deepguard.specs.EnforcerError` here, at construction.

    ``signals`` (per step) holds the values of signals not computed from the frame (vehicle
    state, the ADS's uncertainty): they are merged with the monitors' verdicts. A signal given by
    both a monitor and ``signals`` is a fault of that signal (both values are refused: the step
    cannot know which is right, and it never raises); a signal given by neither is a fault of
    that signal (``missing``); an unknown name in ``signals`` faults every signal (the
    enforcer's rule). ``signals`` that is not a mapping (e.g. a faulted
    :class:`~deepguard.specs.Verdict`: the source of the extra signals failed) faults every
    signal. A v1 enforcer has no other signal, so any non-empty ``signals`` is a fault.

    ``human`` is the driver event: ``"takeover"`` when the human takes over after a hand-over
    request, ``"reengage"`` to give control back to the ADS, else ``"none"``.
    """

    def __init__(self, monitor: Any, enforcer: Enforcer) -> None:
        self.monitor, self.enforcer = monitor, enforcer
        automaton = getattr(enforcer, "automaton", None)
        self.signal_names: tuple[str, ...] = tuple(getattr(automaton, "signals", ()) or ())
        self._monitors: tuple[tuple[str, Any], ...] | None = None
        self._pool: ThreadPoolExecutor | None = None
        if isinstance(monitor, Mapping):
            if not self.signal_names:
                raise EnforcerError(
                    "a mapping of monitors needs a v2 (multi-signal) enforcer; "
                    "a v1 guard takes one monitor"
                )
            unknown = [name for name in monitor if name not in self.signal_names]
            if unknown:
                raise EnforcerError(
                    f"monitors for unknown signal(s) {unknown}; "
                    f"the spec's signals: {', '.join(self.signal_names)}"
                )
            self._monitors = tuple(monitor.items())

    def reset(self) -> None:
        """Start a new run (every monitor and the enforcer)."""
        if self._monitors is None:
            self.monitor.reset()
        else:
            for _, monitor in self._monitors:
                monitor.reset()
        self.enforcer.reset()

    def step(
        self,
        frame: Any,
        command: Any,
        speed: float,
        human: str = "none",
        signals: Mapping[str, Any] | Verdict | None = None,
    ) -> GuardStep:
        """Score ``frame``, merge ``signals``, edit ``command`` (steer, throttle, brake)."""
        return self.decide(self.score(frame), command, speed, human=human, signals=signals)

    def score(self, frame: Any) -> Any:
        """The monitors' verdict(s) on ``frame`` (never raises: a raising monitor is a fault)."""
        if self._monitors is None:
            return _score(self.monitor, frame)
        return {name: _score(monitor, frame) for name, monitor in self._monitors}

    def score_async(self, frame: Any) -> Future[Any]:
        """:meth:`score` on a worker thread of its own, so that the ADS can compute O meanwhile.

        Torch and numpy release the GIL, so on two cores the monitor's forward pass and the
        ADS's run side by side; pass ``future.result()`` to :meth:`decide`. The monitors are
        stepped in the order of the calls, one frame at a time, so the verdicts are the same as
        :meth:`step`'s. Call at most one ``score_async`` per :meth:`decide`.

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
        signals: Mapping[str, Any] | Verdict | None = None,
    ) -> GuardStep:
        """The enforcer's half of :meth:`step`: merge ``signals`` into ``verdict``, edit O."""
        if signals is not None:
            if self._monitors is None:
                verdict = self._merge_single(verdict, signals)
            else:
                verdict = self._merge(verdict, signals)
        decision = self.enforcer.step(verdict, command, speed, human=human)
        return GuardStep(verdict, decision, decision.command)

    def close(self) -> None:
        """Stop the scoring thread of :meth:`score_async` (a new one starts when needed)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def _every_signal_faulted(self, reason: str) -> Any:
        if not self.signal_names:
            return Verdict.faulted(reason)
        return {name: Verdict.faulted(reason) for name in self.signal_names}

    def _merge(self, verdicts: dict[str, Any], signals: Any) -> Any:
        """The monitors' verdicts with ``signals`` added; a name given twice is its fault."""
        if not isinstance(signals, Mapping):
            reason = getattr(signals, "reason", "") if getattr(signals, "fault", False) else ""
            return self._every_signal_faulted(
                str(reason) or f"signals must be a mapping, got {type(signals).__name__}"
            )
        merged = dict(verdicts)
        for name, value in signals.items():
            if name in verdicts:
                value = Verdict.faulted(f"{name} given by both its monitor and signals")
            merged[name] = value
        return merged

    def _merge_single(self, verdict: Any, signals: Any) -> Any:
        """One monitor's output with ``signals``: a mapping output (or a one-signal v2 spec's
        verdict) is merged; a v1 spec takes no extra signal, so a non-empty one is a fault."""
        if isinstance(signals, Mapping) and not signals:
            return verdict
        if isinstance(verdict, Mapping):
            return self._merge(dict(verdict), signals)
        if len(self.signal_names) == 1:
            return self._merge({self.signal_names[0]: verdict}, signals)
        if not self.signal_names:
            return Verdict.faulted(f"a v1 spec takes no extra signals, got {_names(signals)}")
        return verdict  # one verdict for a multi-signal spec: the enforcer faults every signal


def _names(signals: Any) -> str:
    return str(list(signals)) if isinstance(signals, Mapping) else type(signals).__name__
