"""Loop adapters: plug the guard (monitor + enforcer) into any control loop.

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
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

from deepguard.specs import Verdict

if TYPE_CHECKING:
    from .edits import Command
    from .runtime import Decision, Enforcer

#: The key of the guard's report in a gymnasium ``info`` dict.
INFO_KEY = "deepguard"


class GuardStep(NamedTuple):
    """One guarded step: the monitor's verdict, the enforcer's decision and O′."""

    verdict: Any
    decision: Decision
    command: Command


class Guard:
    """Monitor + enforcer for any loop: ``step(frame, command, speed, human)`` → O′.

    ``human`` is the driver event: ``"takeover"`` when the human takes over after a hand-over
    request, ``"reengage"`` to give control back to the ADS, else ``"none"``. The monitor may be
    any object with ``step(frame)`` returning a verdict (or a score) and ``reset()``; a monitor
    that raises is treated as a fault (the spec's fail-safe band), never as a crash.
    """

    def __init__(self, monitor: Any, enforcer: Enforcer) -> None:
        self.monitor, self.enforcer = monitor, enforcer

    def reset(self) -> None:
        """Start a new run."""
        self.monitor.reset()
        self.enforcer.reset()

    def step(self, frame: Any, command: Any, speed: float, human: str = "none") -> GuardStep:
        """Score ``frame``, edit ``command`` (steer, throttle, brake)."""
        try:
            verdict = self.monitor.step(frame)
        except Exception as exc:  # noqa: BLE001 - a failing monitor must not stop the car
            verdict = Verdict.faulted(f"monitor raised {type(exc).__name__}: {exc}")
        decision = self.enforcer.step(verdict, command, speed, human=human)
        return GuardStep(verdict, decision, decision.command)
