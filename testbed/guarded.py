"""Plugging the guard into the testbed: ``AnomalyEnv`` injects weather on the observations of
any gymnasium env; ``Guard`` and ``GuardedEnv`` live in :mod:`deepguard.enforcer.adapters` and
are re-exported here (wrap ``AnomalyEnv`` inside ``GuardedEnv``).

>>> import numpy as np
>>> from deepguard.specs import Verdict
>>> class Mon:
...     def reset(self): pass
...     def step(self, frame): return Verdict(zone=4, score=1.0, error=1.0)  # B3
>>> from deepguard.enforcer import Enforcer, compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> spec = load_spec(shipped_spec_path())
>>> guard = Guard(Mon(), Enforcer(compile_spec(spec), bands=spec.bands.resolve()))
>>> out = guard.step(np.zeros((96, 96, 3), np.uint8), (0.0, 1.0, 0.0), speed=10.0)
>>> out.command.throttle, out.decision.level
(0.0, 3)
"""

from __future__ import annotations

from typing import Any

from deepguard.enforcer.adapters import (  # noqa: F401 - re-exported for testbed users
    INFO_KEY,
    Guard,
    GuardStep,
    car_speed,
)


def _gym_wrapper() -> type:
    import gymnasium as gym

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

    return AnomalyEnv


def __getattr__(name: str) -> Any:
    if name == "GuardedEnv":
        from deepguard.enforcer import adapters

        return adapters.GuardedEnv
    if name == "AnomalyEnv":
        globals()["AnomalyEnv"] = _gym_wrapper()
        return globals()["AnomalyEnv"]
    raise AttributeError(name)
