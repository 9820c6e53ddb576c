"""Loop adapters: plug the guard (monitor + enforcer) into any control loop.

``Guard(monitor, enforcer)`` serves hand-written loops; ``GuardedEnv(env, monitor, enforcer)``
is a gymnasium wrapper that scores each observation, edits the agent's action O → O′ before the
environment sees it, and reports under one ``info["deepguard"]`` key. Importing this module
loads neither numpy nor gymnasium: ``GuardedEnv`` imports gymnasium when first used, so the
enforcer still runs in a minimal process.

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

import math
from typing import Any, NamedTuple

INFO_KEY = "deepguard"


def car_speed(env: Any) -> float:
    """Speed (m/s) of a CarRacing car, from ``env.unwrapped.car``; NaN when there is none."""
    car = getattr(getattr(env, "unwrapped", env), "car", None)
    if car is None:
        return math.nan
    vx, vy = car.hull.linearVelocity
    return math.hypot(float(vx), float(vy))


class GuardStep(NamedTuple):
    """One guarded step: the monitor's verdict, the enforcer's decision and O′."""

    verdict: Any
    decision: Any
    command: Any


class Guard:
    """Monitor + enforcer for any loop: ``step(frame, command, speed, human)`` → O′.

    ``human`` is the driver event: ``"takeover"`` when the human takes over after a hand-over
    request, ``"reengage"`` to give control back to the ADS, else ``"none"``. The monitor may be
    any object with ``step(frame)`` returning a verdict (or a score) and ``reset()``; a monitor
    that raises is treated as a fault (the spec's fail-safe band), never as a crash.
    """

    def __init__(self, monitor: Any, enforcer: Any) -> None:
        self.monitor, self.enforcer = monitor, enforcer

    def reset(self) -> None:
        """Start a new run."""
        self.monitor.reset()
        self.enforcer.reset()

    def step(self, frame: Any, command: Any, speed: float, human: str = "none") -> GuardStep:
        """Score ``frame``, edit ``command`` (steer, throttle, brake)."""
        from deepguard.specs import Verdict

        try:
            verdict = self.monitor.step(frame)
        except Exception as exc:  # noqa: BLE001 - a failing monitor must not stop the car
            verdict = Verdict.faulted(f"monitor raised {type(exc).__name__}: {exc}")
        decision = self.enforcer.step(verdict, command, speed, human=human)
        return GuardStep(verdict, decision, decision.command)


def _gym_wrapper() -> type:
    import gymnasium as gym
    import numpy as np

    class GuardedEnv(gym.Wrapper):
        """Gymnasium wrapper that guards the actions of any agent.

        The observation the agent acted on is scored; the edited action goes to the inner env;
        ``info["deepguard"]`` holds the verdict, the decision and the original action. Call
        :meth:`human_event` (``"takeover"``, ``"reengage"``) to pass driver events on the next
        step; ``speed_fn(env)`` gives the vehicle speed (default: CarRacing's car).
        ``skip_frames`` idle steps run unguarded after each reset (e.g. 50 for CarRacing,
        whose first second zooms in and is not a nominal picture).

        >>> import gymnasium as gym, numpy as np
        >>> from deepguard.enforcer import Enforcer, compile_spec
        >>> from deepguard.specs import Verdict, load_spec, shipped_spec_path
        >>> class Quiet:
        ...     def reset(self): pass
        ...     def step(self, frame): return Verdict(zone=0, score=0.0, error=0.0)
        >>> spec = load_spec(shipped_spec_path())
        >>> env = GuardedEnv(gym.make("CarRacing-v3"), Quiet(), Enforcer(compile_spec(spec)))
        >>> _ = env.reset(seed=1)
        >>> _, _, _, _, info = env.step(np.array([0.0, 0.5, 0.0]))
        >>> info["deepguard"]["state"], info["deepguard"]["intervened"]
        ('NOMINAL', False)
        >>> env.close()
        """

        def __init__(
            self,
            env: Any,
            monitor: Any,
            enforcer: Any,
            speed_fn: Any = car_speed,
            skip_frames: int = 0,
        ) -> None:
            super().__init__(env)
            self.skip_frames = int(skip_frames)
            self.guard = Guard(monitor, enforcer)
            self.speed_fn = speed_fn
            self._obs: Any = None
            self._event = "none"

        @property
        def monitor(self) -> Any:
            """The monitor."""
            return self.guard.monitor

        @property
        def enforcer(self) -> Any:
            """The enforcer."""
            return self.guard.enforcer

        def human_event(self, event: str) -> None:
            """Pass a driver event (``takeover``/``reengage``) with the next step."""
            self._event = event

        def reset(self, **kwargs: Any) -> tuple[Any, dict]:
            obs, info = self.env.reset(**kwargs)
            idle = np.zeros(self.env.action_space.shape, dtype=self.env.action_space.dtype)
            for _ in range(self.skip_frames):
                obs, *_ = self.env.step(idle)
            self.guard.reset()
            self._obs, self._event = obs, "none"
            return obs, info

        def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
            speed = float(self.speed_fn(self.env))
            g = self.guard.step(
                self._obs, action, 0.0 if math.isnan(speed) else speed, human=self._event
            )
            self._event = "none"
            original = np.asarray(action)
            dtype = original.dtype if original.dtype.kind == "f" else np.float64
            edited = np.asarray(g.command, dtype=dtype)
            obs, reward, terminated, truncated, info = self.env.step(edited)
            self._obs = obs
            d = g.decision
            info = dict(info)
            info[INFO_KEY] = {
                "verdict": g.verdict,
                "band": d.band,
                "state": d.state,
                "level": d.level,
                "mode": d.mode,
                "warning": d.warning,
                "handover": d.handover,
                "intervened": d.intervened,
                "reason": d.reason,
                "action": original,
                "edited_action": edited,
            }
            return obs, reward, terminated, truncated, info

    return GuardedEnv


_CLASSES: dict[str, type] = {}


def __getattr__(name: str) -> Any:
    if name == "GuardedEnv":
        if name not in _CLASSES:
            _CLASSES[name] = _gym_wrapper()
        return _CLASSES[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
