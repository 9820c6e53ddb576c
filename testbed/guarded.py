"""Plugging the guard into a loop: a gymnasium wrapper and a plain-loop helper.

``GuardedEnv(env, monitor, enforcer)`` scores each observation with the monitor, edits the
agent's action O → O′ with the enforcer before the environment sees it, and reports under one
``info["deepguard"]`` key. ``Guard(monitor, enforcer)`` does the same for a hand-written loop.
``AnomalyEnv(env, anomaly_config)`` injects weather on the observations (wrap it inside).

>>> import numpy as np
>>> from deepguard.specs import Verdict
>>> class Mon:
...     def reset(self): pass
...     def step(self, frame): return Verdict(band=4, score=1.0, error=1.0)  # B3
>>> from deepguard.enforcer import Enforcer, compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> spec = load_spec(shipped_spec_path())
>>> guard = Guard(Mon(), Enforcer(compile_spec(spec), bands=spec.bands.resolve()))
>>> out = guard.step(np.zeros((96, 96, 3), np.uint8), (0.0, 1.0, 0.0), speed=10.0)
>>> out.command.throttle, out.decision.level
(0.0, 3)
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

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
    request, ``"reengage"`` to give control back to the ADS, else ``"none"``.
    """

    def __init__(self, monitor: Any, enforcer: Any) -> None:
        self.monitor, self.enforcer = monitor, enforcer

    def reset(self) -> None:
        """Start a new run."""
        self.monitor.reset()
        self.enforcer.reset()

    def step(self, frame: np.ndarray, command: Any, speed: float, human: str = "none") -> GuardStep:
        """Score ``frame``, edit ``command`` (steer, throttle, brake)."""
        verdict = self.monitor.step(frame)
        decision = self.enforcer.step(verdict, tuple(float(c) for c in command), speed, human=human)
        return GuardStep(verdict, decision, decision.command)


def _gym_wrapper() -> type:
    import gymnasium as gym

    class GuardedEnv(gym.Wrapper):
        """Gymnasium wrapper that guards the actions of any agent.

        The observation the agent acted on is scored; the edited action goes to the inner env;
        ``info["deepguard"]`` holds the verdict, the decision and the original action. Call
        :meth:`human_event` (``"takeover"``, ``"reengage"``) to pass driver events on the next
        step; ``speed_fn(env)`` gives the vehicle speed (default: CarRacing's car).
        ``skip_frames`` idle steps run unguarded after each reset (``ZOOM_FRAMES`` for
        CarRacing, whose first second zooms in and is not a nominal picture).

        >>> import numpy as np
        >>> from deepguard.testbed.sim import make_env
        >>> from deepguard.specs import Verdict
        >>> class Mon:
        ...     def reset(self): pass
        ...     def step(self, frame): return Verdict(band=0, score=0.0, error=0.0)
        >>> from deepguard.enforcer import Enforcer, compile_spec
        >>> from deepguard.specs import load_spec, shipped_spec_path
        >>> spec = load_spec(shipped_spec_path())
        >>> env = GuardedEnv(make_env(), Mon(), Enforcer(compile_spec(spec)))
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
            for _ in range(self.skip_frames):  # e.g. CarRacing's zoom-in, unguarded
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
            edited = np.asarray(
                g.command,
                dtype=np.asarray(action).dtype
                if np.asarray(action).dtype.kind == "f"
                else np.float64,
            )
            obs, reward, terminated, truncated, info = self.env.step(edited)
            self._obs = obs
            d = g.decision
            info = dict(info)
            info[INFO_KEY] = {
                "verdict": g.verdict,
                "band": getattr(d, "band", None),
                "state": d.state,
                "level": d.level,
                "mode": d.mode,
                "warning": d.warning,
                "handover": d.handover,
                "intervened": d.intervened,
                "reason": d.reason,
                "action": np.asarray(action),
                "edited_action": edited,
            }
            return obs, reward, terminated, truncated, info

    class AnomalyEnv(gym.ObservationWrapper):
        """Observation wrapper that injects an anomaly (``AnomalyConfig``) on every frame.

        The step counter (for the intensity ramp) restarts with each ``reset``.

        >>> from deepguard.testbed.anomalies import AnomalyConfig, Ramp
        >>> from deepguard.testbed.sim import make_env
        >>> env = AnomalyEnv(make_env(), AnomalyConfig(kind="fog", ramp=Ramp(start=0)))
        >>> env.reset(seed=1)[0].shape
        (96, 96, 3)
        >>> env.close()
        """

        def __init__(self, env: Any, config: Any) -> None:
            from .anomalies import AnomalyInjector

            super().__init__(env)
            self.injector = AnomalyInjector(config)
            self.t = 0

        def reset(self, **kwargs: Any) -> tuple[Any, dict]:
            self.t = 0
            self.injector.reset()
            return super().reset(**kwargs)

        def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
            self.t += 1
            return super().step(action)

        def observation(self, observation: Any) -> Any:
            return self.injector(observation, self.t)

    return {"GuardedEnv": GuardedEnv, "AnomalyEnv": AnomalyEnv}


def __getattr__(name: str) -> Any:
    if name in ("GuardedEnv", "AnomalyEnv"):
        globals().update(_gym_wrapper())
        return globals()[name]
    raise AttributeError(name)
